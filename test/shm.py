"""Fast DDS's shared-memory files left behind by processes that died or were killed.

Fast DDS keeps its shared-memory transport in /dev/shm: segments (``fastrtps_<id>``),
ports (``fastrtps_port<N>``) and each port's named mutex (``sem.fastrtps_port<N>_mutex``).
A process killed (SIGKILL) or frozen while it held a port's mutex leaves that mutex
locked: every process that later opens the port -- any participant on the machine, in
any domain -- then waits for it forever while it creates its node (seen here: rclpy's
``Node()`` spinning in boost's ``priv_open_or_create``). The tests kill processes on
purpose (and a failing test may leave one), so before each test that starts ROS
processes, every such file that no live process has open or mapped, and that is older
than 10 s (so that one being created right now is left alone), is removed -- what
Fast DDS's own ``fastdds shm clean`` does for files nobody uses.
"""

from __future__ import annotations

import glob
import os
import time

#: Files younger than this are never removed: their creator may be initialising them.
MIN_AGE_S = 10.0
PATTERNS = ('/dev/shm/fastrtps_*', '/dev/shm/sem.fastrtps_*')


def _in_use() -> set[str]:
    """Every /dev/shm file some live process has open or mapped."""
    used: set[str] = set()
    for pid in os.listdir('/proc'):
        if not pid.isdigit():
            continue
        try:
            for fd in os.listdir(f'/proc/{pid}/fd'):
                try:
                    used.add(os.readlink(f'/proc/{pid}/fd/{fd}'))
                except OSError:
                    pass
            with open(f'/proc/{pid}/maps') as maps:
                for line in maps:
                    if '/dev/shm/' in line:
                        used.add(line.split(None, 5)[-1].strip())
        except OSError:  # the process ended meanwhile, or is not ours to read
            continue
    return used


def clean_stale_fastdds_files() -> list[str]:
    """Remove the Fast DDS shared-memory files nobody uses; returns what was removed."""
    candidates = [path for pattern in PATTERNS for path in glob.glob(pattern)]
    if not candidates:
        return []
    now = time.time()
    old = []
    for path in candidates:
        try:
            if now - os.stat(path).st_mtime > MIN_AGE_S:
                old.append(path)
        except OSError:
            pass
    if not old:
        return []
    used = _in_use()
    removed = []
    for path in old:
        if path in used:
            continue
        try:
            os.remove(path)
            removed.append(path)
        except OSError:
            pass
    return removed
