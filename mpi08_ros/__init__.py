"""mpi08_ros: the MPI08 human-motion database as ROS 2 topics and MCAP recordings.

The dataset layer needs no ROS::

    from mpi08_ros import open_take
    take = open_take('/data/MPI08', take='ab_walk_01')

Importing the package itself is cheap: the names below are loaded on first use
(PEP 562), so that ``import mpi08_ros.geometry`` does not load the dataset layer
and a command can install its signal handlers before numpy is imported.
"""

from __future__ import annotations

import importlib
from importlib import metadata
from typing import TYPE_CHECKING, Any

try:  # the one place the version is written is setup.py; installed metadata carries it
    __version__ = metadata.version('mpi08_ros')
except metadata.PackageNotFoundError:  # pragma: no cover - run from a bare source tree
    __version__ = '0+unknown'

#: Public name -> the module that defines it.
_EXPORTS = {
    'DatasetError': '.dataset', 'DatasetWarning': '.dataset', 'Frame': '.dataset',
    'Take': '.dataset', 'open_take': '.dataset',
    'Interrupted': '.errors', 'Mpi08Error': '.errors', 'OptionError': '.errors',
    'OutputError': '.errors',
    'StreamOptions': '.options', 'TakeOptions': '.options',
}

__all__ = ['DatasetError', 'DatasetWarning', 'Frame', 'Interrupted', 'Mpi08Error', 'OptionError',
           'OutputError', 'StreamOptions', 'Take', 'TakeOptions', 'open_take', '__version__']

if TYPE_CHECKING:
    from mpi08_ros.dataset import DatasetError, DatasetWarning, Frame, Take, open_take
    from mpi08_ros.errors import Interrupted, Mpi08Error, OptionError, OutputError
    from mpi08_ros.options import StreamOptions, TakeOptions


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value
