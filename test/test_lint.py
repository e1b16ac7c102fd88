"""Style and simple bug patterns (ruff: pycodestyle, pyflakes, bugbear), like ament_flake8."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = Path(sys.executable).parent / 'ruff'
    result = subprocess.run([str(ruff), 'check', 'mpi08_ros', 'bench', 'test', 'launch', 'tools',
                             'setup.py'], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_benchmark_module_imports():
    """make bench, soak, stress and flake run these: a module moved in the package must not
    break them unseen (geometry_bench once imported names that had moved)."""
    modules = sorted(p.stem for p in (REPO / 'bench').glob('*.py') if p.stem != '__init__')
    code = '; '.join(f'import bench.{name}' for name in modules)
    result = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                            text=True, timeout=120, env={**os.environ, 'PYTHONPATH': str(REPO)})
    assert result.returncode == 0, result.stderr
