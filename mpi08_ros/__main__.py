"""``python -m mpi08_ros <verb> ...``: the same as ``mpi08 <verb> ...``."""

from mpi08_ros.cli.main import main

main()
