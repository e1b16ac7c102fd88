"""The cleaner of Fast DDS's abandoned shared-memory files (test/shm.py) removes exactly
the files nobody uses, and never one that is new or held."""

from __future__ import annotations

import mmap
import os
import time

import shm


def test_removes_old_unused_files_and_keeps_new_or_held_ones(tmp_path, monkeypatch):
    monkeypatch.setattr(shm, 'PATTERNS', (str(tmp_path / 'fastrtps_*'),
                                          str(tmp_path / 'sem.fastrtps_*')))
    old, held, mapped, new = (tmp_path / name for name in (
        'fastrtps_port7001', 'fastrtps_port7002', 'sem.fastrtps_port7003_mutex',
        'fastrtps_port7004'))
    for path in (old, held, mapped, new):
        path.write_bytes(bytes(4096))
    an_hour_ago = time.time() - 3600
    for path in (old, held, mapped):
        os.utime(path, (an_hour_ago, an_hour_ago))
    with open(held, 'rb'), open(mapped, 'r+b') as stream, \
            mmap.mmap(stream.fileno(), 4096):
        assert shm.clean_stale_fastdds_files() == [str(old)]
    assert not old.exists() and held.exists() and mapped.exists() and new.exists()
