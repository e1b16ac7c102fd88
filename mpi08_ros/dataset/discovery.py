"""Finding a take's files under a directory, up to the whole database root.

A directory is searched recursively for ``MeshModel*.dat``, ``SensorOris*.dat``,
``proj??.dat`` and ``MPI_<actor>_<seq>_<take>_<fps>_<view>.mat|.dat`` files.
Takes are named by their silhouette files (``<actor>_<seq>_<take>``). Where
several files of one kind could serve a take (the database root holds every
actor's), each file is scored by how many of the take's components (actor,
sequence, take number) appear among its folder names and file-name tokens; a
file goes to the takes it fits best, and the most specific file wins. A tie is
an error that lists the candidates, settled by the explicit overrides.
"""

from __future__ import annotations

import errno
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from mpi08_ros.dataset._text import describe_os_error
from mpi08_ros.dataset.cameras import view_of
from mpi08_ros.dataset.errors import DatasetWarning, DiscoveryError
from mpi08_ros.dataset.sensors import VARIANTS, variant_of
from mpi08_ros.dataset.silhouettes import SilhouetteName, parse_silhouette_name

#: Actors of the MPI08 database, used to tell one actor's files from another's.
KNOWN_ACTORS = ('ab', 'br', 'hb', 'mm')
#: Bounds that keep a scan of a wrong directory (say ``/``) from running away.
MAX_DEPTH = 32
MAX_ENTRIES = 500_000


@dataclass(frozen=True)
class Inventory:
    """Every take file found under a root, by kind."""

    root: Path
    meshes: tuple[Path, ...]
    sensors: dict[str, tuple[Path, ...]]
    projections: dict[int, tuple[Path, ...]]
    silhouettes: tuple[tuple[Path, SilhouetteName], ...]

    def take_ids(self) -> list[str]:
        """The takes named by silhouette files, sorted."""
        return sorted({name.take_id for _, name in self.silhouettes})


@dataclass(frozen=True)
class TakeFiles:
    """The files that make up one take.

    Attributes:
        root: the directory searched.
        take_id: ``<actor>_<seq>_<take>``.
        actor, sequence, take: its components.
        mesh: MeshModel.dat.
        sensors: SensorOris file per orientation variant found.
        projections: proj??.dat per view, for the views that also have silhouettes.
        silhouettes: silhouette file per view (``.mat`` preferred over ``.dat``).
        skipped_views: views left out, with the reason.
        warnings: what discovery noticed.
    """

    root: Path
    take_id: str
    actor: str
    sequence: str
    take: str
    mesh: Path
    sensors: dict[str, Path]
    projections: dict[int, Path]
    silhouettes: dict[int, Path]
    skipped_views: dict[int, str] = field(default_factory=dict)
    warnings: tuple[DatasetWarning, ...] = ()


def _is_take_file_name(name: str) -> bool:
    lowered = name.lower()
    return (lowered.endswith('.dat') and (lowered.startswith(('meshmodel', 'sensororis')) or
                                          view_of(name) is not None)) or \
        parse_silhouette_name(name) is not None


def _walk(root: Path) -> list[Path]:
    """All non-directory entries under root, following directory links once.

    A link back to a directory on the current path is a loop and an error;
    a second link to a directory already scanned is skipped. A directory named
    like a take file is listed as a file, so that reading it says what is wrong.
    """
    try:
        top = root.stat()
    except FileNotFoundError:
        raise DiscoveryError(root, 'no such directory') from None
    except OSError as exc:
        raise DiscoveryError(root, describe_os_error(exc)) from None
    if not root.is_dir():
        raise DiscoveryError(root, 'is not a directory (pass the take or database directory)')
    files: list[Path] = []
    visited = {(top.st_dev, top.st_ino)}
    stack: list[tuple[Path, tuple[tuple[int, int], ...], int]] = [
        (root, ((top.st_dev, top.st_ino),), 0)]
    entries = 0
    while stack:
        directory, ancestors, depth = stack.pop()
        try:
            with os.scandir(directory) as iterator:
                children = sorted(iterator, key=lambda entry: entry.name)
        except OSError as exc:
            raise DiscoveryError(directory, f'directory {describe_os_error(exc)}') from None
        for entry in children:
            entries += 1
            if entries > MAX_ENTRIES:
                raise DiscoveryError(root, f'more than {MAX_ENTRIES} entries under this '
                                     f'directory; point at the take or database directory')
            path = Path(entry.path)
            try:
                is_dir = entry.is_dir(follow_symlinks=True)
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise DiscoveryError(path, 'symlink loop (the link resolves to itself)') \
                        from None
                raise DiscoveryError(path, describe_os_error(exc)) from None
            if not is_dir or _is_take_file_name(entry.name):
                files.append(path)
                continue
            try:
                info = entry.stat(follow_symlinks=True)
            except OSError as exc:
                raise DiscoveryError(path, describe_os_error(exc)) from None
            key = (info.st_dev, info.st_ino)
            if key in ancestors:
                raise DiscoveryError(path, f'symlink loop: the link points back to '
                                     f'{os.path.realpath(path)}, which contains it')
            if key in visited:
                continue
            if depth + 1 > MAX_DEPTH:
                raise DiscoveryError(path, f'directories nested more than {MAX_DEPTH} deep')
            visited.add(key)
            stack.append((path, ancestors + (key,), depth + 1))
    return sorted(files)


def scan(root: Path | str) -> Inventory:
    """Find every take file under ``root`` (recursively)."""
    root = Path(root)
    meshes: list[Path] = []
    sensors: dict[str, list[Path]] = {variant: [] for variant in VARIANTS}
    projections: dict[int, list[Path]] = {}
    silhouettes: list[tuple[Path, SilhouetteName]] = []
    for path in _walk(root):
        name = path.name
        lowered = name.lower()
        if lowered.startswith('meshmodel') and lowered.endswith('.dat'):
            meshes.append(path)
        elif lowered.startswith('sensororis') and lowered.endswith('.dat'):
            variant = variant_of(name)
            if variant is not None:
                sensors[variant].append(path)
        elif (view := view_of(name)) is not None:
            projections.setdefault(view, []).append(path)
        elif (parsed := parse_silhouette_name(name)) is not None:
            silhouettes.append((path, parsed))
    return Inventory(
        root=root,
        meshes=tuple(meshes),
        sensors={variant: tuple(paths) for variant, paths in sensors.items()},
        projections={view: tuple(paths) for view, paths in sorted(projections.items())},
        silhouettes=tuple(silhouettes),
    )


def _tokens(path: Path, root: Path) -> set[str]:
    try:
        relative = path.relative_to(root)
    except ValueError:
        relative = Path(path.name)
    parts = list(relative.parent.parts) + [relative.stem]
    return {token for part in parts for token in re.split(r'[^0-9a-z]+', part.lower()) if token}


def _same(token: str, component: str) -> bool:
    if token.isdigit() and component.isdigit():
        return int(token) == int(component)
    return token == component


@dataclass(frozen=True)
class _TakeKey:
    take_id: str
    actor: str
    sequence: str
    take: str

    def components(self) -> tuple[str, ...]:
        parts = [self.actor.lower(), self.take.lower()]
        parts += [token for token in re.split(r'[^0-9a-z]+', self.sequence.lower()) if token]
        return tuple(parts)


def _score(tokens: set[str], key: _TakeKey) -> int:
    return sum(1 for component in key.components() if any(_same(t, component) for t in tokens))


def _pick(kind: str, paths: tuple[Path, ...], key: _TakeKey, all_keys: list[_TakeKey],
          inventory: Inventory, override: str) -> Path | None:
    """The one file of a kind that belongs to a take, or None if there is none."""
    actors = {k.actor.lower() for k in all_keys} | set(KNOWN_ACTORS)
    best: list[Path] = []
    best_score = -1
    for path in paths:
        tokens = _tokens(path, inventory.root)
        if (tokens & actors) and key.actor.lower() not in tokens:
            continue  # another actor's file
        score = _score(tokens, key)
        if any(_score(tokens, other) > score for other in all_keys):
            continue  # fits another take better
        if score > best_score:
            best, best_score = [path], score
        elif score == best_score:
            best.append(path)
    if len(best) > 1:
        listed = ', '.join(str(p) for p in best)
        raise DiscoveryError(inventory.root, f'several {kind} files fit take {key.take_id}: '
                             f'{listed}; choose one with the {override} override')
    return best[0] if best else None


def select_take(
    inventory: Inventory,
    take: str | None = None,
    *,
    orientations: str = 'calibrated',
    mesh_file: Path | str | None = None,
    sensor_file: Path | str | None = None,
    projection_dir: Path | str | None = None,
    silhouette_files: list[Path | str] | tuple[Path | str, ...] | None = None,
) -> TakeFiles:
    """Choose one take's files from an inventory.

    Args:
        inventory: from :func:`scan`.
        take: ``<actor>_<seq>_<take>`` selector; needed when several takes exist.
        orientations: the variant whose SensorOris file must exist.
        mesh_file: explicit override that replaces discovery of the mesh file.
        sensor_file: explicit override that replaces discovery of the SensorOris file.
        projection_dir: explicit override that replaces discovery of the projection
            files' directory.
        silhouette_files: explicit override that replaces discovery of the silhouette
            files.

    Raises:
        DiscoveryError: no take, several takes without a selector, an unknown
            selector, ambiguous or missing files, or no usable view.
    """
    silhouettes = _silhouette_list(inventory, silhouette_files)
    key, keys = _choose_take(silhouettes, take, inventory.root)
    chosen_silhouettes = _choose_silhouettes(silhouettes, key, inventory.root)
    mesh = _choose_mesh(inventory, key, keys, mesh_file)
    sensors = _choose_sensors(inventory, key, keys, orientations, sensor_file)
    projections = _choose_projections(inventory, key, keys, projection_dir)
    usable, skipped, warnings = _usable_views(chosen_silhouettes, projections, key,
                                              inventory.root)
    return TakeFiles(
        root=inventory.root, take_id=key.take_id, actor=key.actor, sequence=key.sequence,
        take=key.take, mesh=mesh, sensors=sensors,
        projections={view: projections[view] for view in usable},
        silhouettes={view: chosen_silhouettes[view] for view in usable},
        skipped_views=skipped, warnings=tuple(warnings),
    )


# --- the steps of select_take, in order -------------------------------------------------

def _silhouette_list(
    inventory: Inventory,
    silhouette_files: list[Path | str] | tuple[Path | str, ...] | None,
) -> list[tuple[Path, SilhouetteName]]:
    """The silhouette files to choose from: the override's, else the inventory's."""
    if not silhouette_files:
        return list(inventory.silhouettes)
    silhouettes = []
    for given in silhouette_files:
        path = Path(given)
        parsed = parse_silhouette_name(path.name)
        if parsed is None:
            raise DiscoveryError(path, 'silhouette file names must follow '
                                 'MPI_<actor>_<seq>_<take>_<fps>_<view>.mat|.dat')
        silhouettes.append((path, parsed))
    return silhouettes


def _choose_take(silhouettes: list[tuple[Path, SilhouetteName]], take: str | None,
                 root: Path) -> tuple[_TakeKey, list[_TakeKey]]:
    """The selected take, and every take the silhouette files name (sorted)."""
    keys = sorted({_TakeKey(n.take_id, n.actor, n.sequence, n.take) for _, n in silhouettes},
                  key=lambda k: k.take_id)
    if not keys:
        raise DiscoveryError(root, 'no silhouette files (MPI_<actor>_<seq>_<take>_<fps>_<view>'
                             '.mat or .dat) found under this directory: not an MPI08 take')
    if take is None:
        if len(keys) > 1:
            listed = ', '.join(k.take_id for k in keys)
            raise DiscoveryError(root, f'holds {len(keys)} takes: {listed}; choose one with '
                                 f'take:=<actor>_<seq>_<take> (--take)')
        return keys[0], keys
    matches = [k for k in keys if k.take_id.lower() == take.lower()]
    if not matches:
        listed = ', '.join(k.take_id for k in keys)
        raise DiscoveryError(root, f'no take {take!r} here; takes found: {listed}')
    return matches[0], keys


def _choose_silhouettes(silhouettes: list[tuple[Path, SilhouetteName]], key: _TakeKey,
                        root: Path) -> dict[int, Path]:
    """One silhouette file per view of the take, ``.mat`` preferred over ``.dat``."""
    by_view: dict[int, list[Path]] = {}
    for path, parsed in silhouettes:
        if parsed.take_id.lower() == key.take_id.lower():
            by_view.setdefault(parsed.view, []).append(path)
    chosen: dict[int, Path] = {}
    for view, paths in sorted(by_view.items()):
        mats = [p for p in paths if p.suffix.lower() == '.mat']
        pool = mats or paths
        if len(pool) > 1:
            listed = ', '.join(str(p) for p in pool)
            raise DiscoveryError(root, f'several silhouette files for view {view} of take '
                                 f'{key.take_id}: {listed}; choose with silhouette_files')
        chosen[view] = pool[0]
    return chosen


def _choose_mesh(inventory: Inventory, key: _TakeKey, keys: list[_TakeKey],
                 mesh_file: Path | str | None) -> Path:
    """The take's MeshModel.dat: the override, else the one file that fits."""
    if mesh_file is not None:
        return Path(mesh_file)
    found = _pick('MeshModel.dat', inventory.meshes, key, keys, inventory, 'mesh_file')
    if found is None:
        raise DiscoveryError(inventory.root, f'no MeshModel.dat found for take {key.take_id}')
    return found


def _choose_sensors(inventory: Inventory, key: _TakeKey, keys: list[_TakeKey],
                    orientations: str, sensor_file: Path | str | None) -> dict[str, Path]:
    """The SensorOris file of each variant found.

    The ``orientations`` one must exist (the override stands for it).
    """
    sensors: dict[str, Path] = {}
    if sensor_file is not None:
        sensors[orientations] = Path(sensor_file)
    for variant in VARIANTS:
        if variant in sensors:
            continue
        try:
            found = _pick(f'SensorOris ({variant})', inventory.sensors.get(variant, ()), key,
                          keys, inventory, 'sensor_file')
        except DiscoveryError:
            if variant == orientations:
                raise
            continue  # an ambiguous variant that is not used does not stop the take
        if found is not None:
            sensors[variant] = found
    if orientations not in sensors:
        have = ', '.join(sorted(sensors)) or 'none'
        raise DiscoveryError(inventory.root, f'no {_variant_prefix(orientations)}*.dat file '
                             f'found for take {key.take_id} (orientations:={orientations}; '
                             f'variants found: {have})')
    return sensors


def _choose_projections(inventory: Inventory, key: _TakeKey, keys: list[_TakeKey],
                        projection_dir: Path | str | None) -> dict[int, Path]:
    """proj??.dat per view: every one in the override directory, else the files that fit."""
    projections: dict[int, Path] = {}
    if projection_dir is not None:
        directory = Path(projection_dir)
        if not directory.is_dir():
            raise DiscoveryError(directory, 'projection_dir is not a directory')
        for path in sorted(directory.iterdir()):
            view = view_of(path.name)
            if view is not None:
                projections[view] = path
        return projections
    for view, paths in inventory.projections.items():
        found = _pick(f'proj{view:02d}.dat', paths, key, keys, inventory, 'projection_dir')
        if found is not None:
            projections[view] = found
    return projections


def _usable_views(
    silhouettes: dict[int, Path], projections: dict[int, Path], key: _TakeKey, root: Path,
) -> tuple[list[int], dict[int, str], list[DatasetWarning]]:
    """The views with both silhouettes and a projection file.

    The others are skipped with a warning. No usable view is an error.
    """
    skipped: dict[int, str] = {}
    warnings: list[DatasetWarning] = []
    for view in sorted(set(silhouettes) - set(projections)):
        skipped[view] = 'has silhouettes but no projection file (uncalibrated)'
        warnings.append(DatasetWarning(silhouettes[view], f'view {view} has silhouettes '
                                       f'but no proj{view:02d}.dat: skipped (uncalibrated view)'))
    for view in sorted(set(projections) - set(silhouettes)):
        skipped[view] = 'has a projection file but no silhouettes'
        warnings.append(DatasetWarning(projections[view], f'view {view} has a projection file '
                                       f'but no silhouettes for take {key.take_id}: skipped'))
    usable = sorted(set(silhouettes) & set(projections))
    if not usable:
        raise DiscoveryError(root, f'take {key.take_id} has no view with both silhouettes and a '
                             f'projection file (silhouette views: '
                             f'{sorted(silhouettes) or "none"}, projection views: '
                             f'{sorted(projections) or "none"})')
    return usable, skipped, warnings


def _variant_prefix(variant: str) -> str:
    return {'global': 'SensorOrisTaSaOnlyGlobal', 'calibrated': 'SensorOrisTaSa',
            'aligned': 'SensorOrisTa'}[variant]
