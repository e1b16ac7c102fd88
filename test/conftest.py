"""Shared fixtures: generated takes (no downloads), built once per session."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from mpi08_ros.demo.synthetic import DemoOptions, small_options, write_demo_take

from domains import next_domain_id
from shm import clean_stale_fastdds_files

settings.register_profile('default', max_examples=150, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile('fuzz', max_examples=100_000, deadline=None,
                          suppress_health_check=list(HealthCheck))
settings.register_profile('fuzz-quick', max_examples=5_000, deadline=None,
                          suppress_health_check=list(HealthCheck))
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'default'))

# Tests talk to their node processes over DDS on this machine only.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.fixture(scope='session')
def demo_dir(tmp_path_factory) -> Path:
    """The built-in demo take (4 views of 1004x1004, 80 frames)."""
    return write_demo_take(tmp_path_factory.mktemp('demo'), DemoOptions())


@pytest.fixture(scope='session')
def small_dir(tmp_path_factory) -> Path:
    """A quick take: 4 views of 160x120, 24 frames."""
    return write_demo_take(tmp_path_factory.mktemp('small'), small_options())


@pytest.fixture(scope='session')
def take_dir(tmp_path_factory) -> Path:
    """The playback tests' take: 4 views of 160x120, 40 frames (1 s at 40 fps)."""
    return write_demo_take(tmp_path_factory.mktemp('node_take'), small_options(frames=40))


@pytest.fixture(scope='session')
def take(take_dir):
    """``take_dir``, opened."""
    from mpi08_ros import open_take

    return open_take(take_dir)


@pytest.fixture
def make_take(tmp_path):
    """Build a small take variant: ``make_take(rle_layout='B', ...)``."""
    counter = iter(range(1000))

    def build(**changes) -> Path:
        return write_demo_take(tmp_path / f'take{next(counter)}', small_options(**changes))
    return build


@pytest.fixture
def copy_take(tmp_path):
    """A writable copy of a take directory, to break files in."""
    def copy(source: Path, name: str = 'copy') -> Path:
        target = tmp_path / name
        shutil.copytree(source, target, symlinks=True)
        return target
    return copy


def find(root: Path, pattern: str) -> Path:
    """The one file under root matching a glob pattern."""
    matches = sorted(root.rglob(pattern))
    assert len(matches) == 1, matches
    return matches[0]


@pytest.fixture(scope='session', autouse=True)
def no_stale_shared_memory():
    """No Fast DDS shared-memory file of a dead process is left to hang this run (see
    test/shm.py)."""
    clean_stale_fastdds_files()


@pytest.fixture
def ros_env():
    """Environment for this test's ROS processes: its own domain id, localhost only,
    so that tests (and parallel runs) never hear each other."""
    clean_stale_fastdds_files()  # what a process killed by an earlier test left behind
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(next_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env['PYTHONUNBUFFERED'] = '1'
    return env


def pytest_collection_modifyitems(config, items):
    """Modules with slow tests (node processes, colcon) first, in their own order: with one
    worker per core the long multi-process tests then start early and the many short tests
    fill the end, rather than one long test running alone at the end."""
    slow_modules = {item.module.__name__ for item in items if item.get_closest_marker('slow')}
    items.sort(key=lambda item: item.module.__name__ not in slow_modules)
