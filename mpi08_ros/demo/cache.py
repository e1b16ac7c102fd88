"""The built-in demo take, written once to the user's cache directory."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from mpi08_ros import __version__
from mpi08_ros.demo.synthetic import write_demo_take


def demo_take_dir() -> Path:
    """``$XDG_CACHE_HOME/mpi08_ros/demo_take_<version>`` (default ``~/.cache``), made on first use.

    Writing it is safe when several processes start at once.
    """
    cache = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    target = cache / 'mpi08_ros' / f'demo_take_{__version__}'
    if not (target / '.complete').exists():
        staging = target.with_name(f'{target.name}.{os.getpid()}.partial')
        write_demo_take(staging)
        (staging / '.complete').write_text('written by mpi08_ros\n')
        try:
            staging.rename(target)
        except OSError:  # another process finished first
            shutil.rmtree(staging, ignore_errors=True)
    return target
