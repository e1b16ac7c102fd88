"""Database roots laid out like the downloaded MPI08 database, from small generated takes."""

from __future__ import annotations

import shutil
from collections.abc import Iterable
from pathlib import Path

from mpi08_ros.demo.synthetic import small_options, write_demo_take


def build_database(root: Path, sources: Path, takes: Iterable[tuple[str, str, str]],
                   **changes) -> Path:
    """Write each ``(actor, sequence, take)`` under ``sources`` (``small_options`` with
    ``changes``) and arrange it under ``root`` as the database is: actor folders for the
    silhouettes, per-actor meshes under InputFiles/, shared projection matrices, sensor
    files under MPI08_PriorFiles/<actor>/. Adds to an existing root; returns ``root``."""
    for actor, sequence, take in takes:
        source = write_demo_take(sources / f'{actor}_{sequence}_{take}', small_options(
            actor=actor, sequence=sequence, take=take, **changes))
        meshes = root / 'InputFiles' / actor
        meshes.mkdir(parents=True, exist_ok=True)
        shutil.copy(source / 'InputFiles' / 'MeshModel.dat', meshes / 'MeshModel.dat')
        projections = root / 'InputFiles' / 'ProjectionMatrices'
        if not projections.exists():
            shutil.copytree(source / 'InputFiles' / 'ProjectionMatrices', projections)
        priors = root / 'MPI08_PriorFiles' / actor
        priors.mkdir(parents=True, exist_ok=True)
        for path in (source / 'PriorFiles').iterdir():
            shutil.copy(path, priors / path.name)
        silhouettes = root / actor / sequence / 'Silhouettes'
        silhouettes.mkdir(parents=True, exist_ok=True)
        for path in (source / 'Silhouettes').iterdir():
            shutil.copy(path, silhouettes / path.name)
    return root
