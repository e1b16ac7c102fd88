"""mpi08_ros: the MPI08 human-motion database as ROS 2 topics and MCAP recordings.

The dataset layer needs no ROS::

    from mpi08_ros import open_take
    take = open_take('/data/MPI08', take='ab_walk_01')
"""

from .dataset import DatasetError, DatasetWarning, Frame, Take, open_take
from .errors import Mpi08Error, OptionError, OutputError
from .options import StreamOptions, TakeOptions

__version__ = '0.1.0'

__all__ = ['DatasetError', 'DatasetWarning', 'Frame', 'Mpi08Error', 'OptionError', 'OutputError',
           'StreamOptions', 'Take', 'TakeOptions', 'open_take', '__version__']
