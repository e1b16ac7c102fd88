"""Style and simple bug patterns (ruff: pycodestyle, pyflakes, bugbear), like ament_flake8."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = Path(sys.executable).parent / 'ruff'
    result = subprocess.run([str(ruff), 'check', 'mpi08_ros', 'bench', 'test', 'launch', 'tools',
                             'setup.py'], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
