"""ROS domain ids for the suite: one per test, never shared between parallel workers.

pytest-xdist runs the suite in several worker processes at once; each worker gets its own
slice of the valid Fast DDS domain ids (1..232), so two tests running at the same moment
never discover each other's participants. Within a slice ids are reused in turn, long after
the test that used one has stopped its processes.
"""

from __future__ import annotations

import itertools
import os

_FIRST, _LAST = 5, 229  # inclusive; 0 is the default domain, others may use it
_counter = itertools.count()


def next_domain_id() -> int:
    """A domain id that no other running test of this suite uses."""
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw'))
    size = (_LAST - _FIRST + 1) // max(workers, 1)
    return _FIRST + worker * size + next(_counter) % size
