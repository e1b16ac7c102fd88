"""A whole process, timed: wall seconds, CPU seconds and peak RSS, for the benchmarks.

The peak RSS is reported by a small Python process (started with ``-I -S``, about 10 ms)
that runs the command: Linux counts the pages a child shares with its parent between
fork and exec in the child's peak, so a command forked straight from a benchmark process
holding hundreds of MB would report that process's size instead of its own.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

#: Runs argv[2:] with this process's stdout and stderr, writes the peak RSS (KB) of it
#: and its workers (RUSAGE_CHILDREN: the largest of them) to the file argv[1], and exits
#: with its exit code.
_PEAK_RSS = ('import resource, subprocess, sys; code = subprocess.run(sys.argv[2:]).returncode; '
             'open(sys.argv[1], "w").write(str(resource.getrusage(resource.RUSAGE_CHILDREN)'
             '.ru_maxrss)); sys.exit(code)')


def run_timed(args: list[str], env=None, stdout=subprocess.PIPE) -> tuple[float, int, str, float]:
    """(seconds, peak RSS in MB, stdout, CPU seconds: user + system) of a whole process;
    raises RuntimeError with its stderr when it fails."""
    with tempfile.NamedTemporaryFile('r', suffix='.rss') as peak:
        began = time.monotonic()
        process = subprocess.Popen([sys.executable, '-I', '-S', '-c', _PEAK_RSS, peak.name,
                                    *args], stdout=stdout, stderr=subprocess.PIPE, env=env)
        _, status, usage = os.wait4(process.pid, 0)
        seconds = time.monotonic() - began
        out = process.stdout.read().decode() if process.stdout else ''
        err = process.stderr.read().decode()
        for pipe in (process.stdout, process.stderr):
            if pipe:
                pipe.close()
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f'{args[0]} failed: {err}')
        return seconds, int(peak.read()) // 1024, out, usage.ru_utime + usage.ru_stime
