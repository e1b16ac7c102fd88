"""Two hosts on one machine for the tests: network namespaces joined by a veth pair,
optionally a rate-limited link (``tc qdisc ... tbf`` on both ends: netem is not available
on these kernels, tbf is)."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

_pairs = itertools.count()


def ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True)


@contextmanager
def two_hosts(rate: str | None = None) -> Iterator[tuple[str, str]]:
    """Two network namespaces on a private link of their own; ``rate`` (e.g. ``100mbit``)
    limits both ends. Yields their names; skips the test where ``ip netns`` is not
    permitted (it needs root)."""
    if shutil.which('ip') is None:
        pytest.skip('the ip command (iproute2) is not installed')
    suffix = f'{os.getpid() % 10000}{next(_pairs)}'
    a, b = f'mpi08a{suffix}', f'mpi08b{suffix}'
    va, vb = f'va{suffix}', f'vb{suffix}'
    probe = ip('netns', 'add', a)
    if probe.returncode != 0:
        pytest.skip(f'ip netns is not permitted here: {probe.stderr.strip()}')
    steps = [('netns', 'add', b), ('link', 'add', va, 'type', 'veth', 'peer', 'name', vb),
             ('link', 'set', va, 'netns', a), ('link', 'set', vb, 'netns', b),
             ('-n', a, 'addr', 'add', '192.168.251.1/24', 'dev', va),
             ('-n', b, 'addr', 'add', '192.168.251.2/24', 'dev', vb),
             ('-n', a, 'link', 'set', va, 'up'), ('-n', b, 'link', 'set', vb, 'up'),
             ('-n', a, 'link', 'set', 'lo', 'up'), ('-n', b, 'link', 'set', 'lo', 'up'),
             ('-n', a, 'route', 'add', '224.0.0.0/4', 'dev', va),
             ('-n', b, 'route', 'add', '224.0.0.0/4', 'dev', vb)]
    if rate is not None:
        # A token bucket on each end: rate, a bucket of 64 KB, at most 100 ms queued.
        steps += [('-n', host, 'link', 'set', dev, 'txqueuelen', '10000') for host, dev in
                  ((a, va), (b, vb))]
        tc = [['tc', '-n', host, 'qdisc', 'add', 'dev', dev, 'root', 'tbf', 'rate', rate,
               'burst', '64kb', 'latency', '100ms'] for host, dev in ((a, va), (b, vb))]
    else:
        tc = []
    try:
        for step in steps:
            result = ip(*step)
            if result.returncode != 0:
                pytest.skip(f'could not build the test network ({" ".join(step)}): '
                            f'{result.stderr.strip()}')
        for command in tc:
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                pytest.skip(f'tc tbf is not available: {result.stderr.strip()}')
        for host in (a, b):  # what docs/robustness.md asks of a host (the ipfrag ones can
            # be set inside a namespace; net.core.* cannot)
            subprocess.run(['ip', 'netns', 'exec', host, 'sysctl', '-q', '-w',
                            'net.ipv4.ipfrag_high_thresh=134217728',
                            'net.ipv4.ipfrag_time=3'], capture_output=True, text=True)
        yield a, b
    finally:
        ip('netns', 'del', a)
        ip('netns', 'del', b)
