"""Converting many takes: one worker process per take, skipping up-to-date outputs.

Each take is converted by :func:`~mpi08_ros.recording.convert.convert_take` in a
process of its own that exits when the take is done, so a worker's memory is one
take's (the conversion's peak; figures in bench/README.md) and nothing
accumulates over a database. Workers are forked from this process after it has
imported the conversion code, so a take costs a fork, not an interpreter start
(and nothing of ``__main__`` runs again). A take whose output exists and whose
provenance matches (the same source files by sha256 and the same
:func:`~mpi08_ros.recording.convert.output_options`, written by this version) is
skipped unless ``force``.

Signals are flags, never exceptions raised into arbitrary code: in a worker, SIGINT
(a Ctrl-C reaches the whole process group) and SIGTERM set its stop flag, and its
conversion stops at the next frame and removes its ``OUT.partial``. The parent is
given a ``stop`` event (the command's); once it is set, the parent sends every worker
SIGTERM, waits for them, removes what a killed worker may have left and raises
:class:`~mpi08_ros.errors.Interrupted`. A worker whose parent died (SIGKILL) notices it
at its next frame and aborts likewise.
"""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.connection
import os
import signal
import struct
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mpi08_ros import __version__
from mpi08_ros.dataset import frame_range, open_take, take_source_files
from mpi08_ros.errors import Interrupted, Mpi08Error
from mpi08_ros.messages.description import file_entries
from mpi08_ros.options import TakeOptions
from mpi08_ros.outputs import remove_partial
from mpi08_ros.recording.convert import ConvertOptions, convert_take, output_options

#: Seconds between a worker's progress reports (and so its parent-death checks).
PROGRESS_INTERVAL = 0.1
#: Seconds workers get to abort after SIGTERM before they are killed.
STOP_TIMEOUT = 20.0
#: The writer named in a file's provenance; another version's files are reconverted.
WRITER = f'mpi08_ros {__version__}'


@dataclass(frozen=True)
class BatchJob:
    """One take to convert.

    Attributes:
        root: the directory searched for the take (a database root).
        take_id: ``<actor>_<seq>_<take>``.
        out_path: the output file.
        take_options: how to read the take (its ``take`` is ``take_id``).
        options: how to convert.
        force: convert even if the output is up to date.
        describe: words an :class:`~mpi08_ros.errors.Mpi08Error` for the report (a
            module-level function: it is sent to the worker).
    """

    root: Path
    take_id: str
    out_path: Path
    take_options: TakeOptions
    options: ConvertOptions = ConvertOptions()
    force: bool = False
    describe: Callable[[Mpi08Error], str] = str


@dataclass(frozen=True)
class TakeOutcome:
    """What became of one take.

    Attributes:
        take_id: the take.
        status: ``converted``, ``up_to_date`` or ``failed``.
        path: the output file.
        frames, messages, bytes: what was written (``converted``).
        seconds: wall time in the worker.
        fps: the take's frame rate (``converted``).
        error: why it failed, one line (``failed``).
    """

    take_id: str
    status: str
    path: Path
    frames: int = 0
    messages: int = 0
    bytes: int = 0
    seconds: float = 0.0
    fps: float = 0.0
    error: str | None = None


# --- provenance -------------------------------------------------------------------------

def read_provenance(path: Path) -> dict[str, str] | None:
    """The ``mpi08`` metadata record of a finished MCAP file, found through its summary section.

    None for a file that is not one: missing, unfinished, damaged or written by something
    else.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, 'rb') as stream:
            reader = make_reader(stream)
            if reader.get_summary() is None:
                return None
            for record in reader.iter_metadata():
                if record.name == 'mpi08':
                    return dict(record.metadata)
    except (McapError, OSError, struct.error, ValueError):
        return None  # not a file of ours, finished: it is converted again
    return None


def _json(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists, ...)."""
    return json.loads(json.dumps(value))


def is_up_to_date(job: BatchJob) -> bool:
    """Whether ``job.out_path`` is what converting ``job`` would write.

    It is when its provenance names this writer, the same options and the same source
    files (role, name, size and sha256; the files are hashed, a read of each).

    Raises:
        DatasetError: the take's files cannot be found or read.
    """
    recorded = read_provenance(job.out_path)
    if recorded is None or recorded.get('writer') != WRITER:
        return False
    try:
        options = json.loads(recorded.get('options', 'null'))
        files = json.loads(recorded.get('files', 'null'))
    except ValueError:
        return False
    if options != _json(output_options(job.take_options, job.options)):
        return False
    return files == _json(file_entries(take_source_files(job.root, job.take_options)))


# --- one take, in its worker ------------------------------------------------------------

class ParentGone(Exception):
    """The worker's parent process died: the conversion is abandoned."""


def run_job(job: BatchJob, report: Callable[[str, Any], None],
            parent: int | None = None, stop: threading.Event | None = None) -> TakeOutcome:
    """Skip or convert one take.

    ``report(kind, value)`` is called with ``warnings`` (list of str), ``frames`` (the
    frames to convert) and ``progress`` (frames done). With ``parent`` (a process id), the
    conversion stops with :class:`ParentGone` at the first frame after that process has
    died; once ``stop`` is set, with :class:`~mpi08_ros.errors.Interrupted` at the next
    frame (nothing is left of the output either way).

    Raises:
        Mpi08Error: the take cannot be read or its output written.
    """
    began = time.monotonic()
    if not job.force and job.out_path.exists() and is_up_to_date(job):
        return TakeOutcome(job.take_id, 'up_to_date', job.out_path,
                           seconds=time.monotonic() - began)
    take = open_take(job.root, job.take_options)
    report('warnings', [str(warning) for warning in take.warnings])
    start, end = frame_range(take.num_frames, job.options.start_frame, job.options.end_frame)
    frames = end - start + 1
    report('frames', frames)
    last = time.monotonic()

    def progress(done: int) -> None:
        nonlocal last
        if stop is not None and stop.is_set():
            raise Interrupted()
        if parent is not None and os.getppid() != parent:
            raise ParentGone(f'the parent process {parent} died')
        now = time.monotonic()
        if now - last >= PROGRESS_INTERVAL:
            report('progress', done)
            last = now

    summary = convert_take(take, job.out_path, job.options, progress=progress)
    report('progress', frames)
    return TakeOutcome(job.take_id, 'converted', job.out_path, frames=frames,
                       messages=summary.messages, bytes=summary.bytes,
                       seconds=time.monotonic() - began, fps=take.fps)


def _work(job: BatchJob, conn: multiprocessing.connection.Connection, parent: int) -> None:
    """A worker process of ``parent``: one take, its reports and outcome sent on ``conn``."""
    stop = threading.Event()
    for signum in _STOP_SIGNALS:  # a flag: the conversion stops at its next frame
        signal.signal(signum, lambda *_: stop.set())
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)  # blocked by the fork
    try:
        try:
            outcome = run_job(job, lambda kind, value: conn.send((kind, value)), parent, stop)
        except Mpi08Error as exc:
            outcome = TakeOutcome(job.take_id, 'failed', job.out_path, error=job.describe(exc))
        conn.send(('outcome', outcome))
    except (Interrupted, BrokenPipeError, ParentGone):
        # Stopped, or the parent is gone: convert_take removed OUT.partial.
        os._exit(130)
    finally:
        conn.close()


# --- the parent -------------------------------------------------------------------------

@dataclass
class _Worker:
    job: BatchJob
    process: Any  # multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection
    outcome: TakeOutcome | None = None
    closed: bool = False


def _context() -> Any:
    """The ``fork`` context, with the conversion code imported here first.

    Then a worker costs a fork (copy-on-write), not an interpreter start and its imports
    (a fixed cost per take otherwise: bench/README.md), and runs nothing of ``__main__``
    again. This process runs no threads while it forks (the command's progress bar has no
    monitor thread).
    """
    import importlib

    for module in _PRELOAD:
        importlib.import_module(module)
    return multiprocessing.get_context('fork')


#: What every worker needs: imported before the first fork.
_PRELOAD = ('scipy.io', 'scipy.spatial.transform', 'mcap.reader',
            'mpi08_ros.recording.mcap_writer',
            'mpi08_ros.recording.recorder')


#: Held back while a worker is forked (see :func:`_signals_blocked`).
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def _signals_blocked() -> Iterator[None]:
    """SIGINT and SIGTERM held back while a worker is forked.

    The child starts with them blocked and unblocks them once its own handlers are in
    place (no window in which they raise elsewhere); here they are delivered on leaving.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


def _exit_reason(process: Any) -> str:
    code = process.exitcode
    if code is not None and code < 0:
        name = signal.Signals(-code).name
        hint = ' (out of memory?)' if -code == signal.SIGKILL else ''
        return f'its worker process was killed by {name}{hint}'
    return f'its worker process exited with code {code} without a result (see above)'


def _stop(workers: Sequence[_Worker]) -> None:
    """Abort every worker (SIGTERM, then SIGKILL after STOP_TIMEOUT).

    The temporary files they leave are removed.
    """
    for worker in workers:
        if worker.process.is_alive():
            worker.process.terminate()
    deadline = time.monotonic() + STOP_TIMEOUT
    for worker in workers:
        worker.process.join(max(0.0, deadline - time.monotonic()))
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join()
        worker.conn.close()
        remove_partial(worker.job.out_path)


#: Seconds between the parent's looks at its ``stop`` event while it waits for workers.
STOP_POLL_INTERVAL = 0.05


def convert_all(jobs: Sequence[BatchJob], workers: int,
                on_event: Callable[[str, str, Any], None] = lambda kind, take, value: None,
                stop: threading.Event | None = None) -> list[TakeOutcome]:
    """Convert ``jobs`` with at most ``workers`` processes at a time, in order of start.

    ``on_event(kind, take_id, value)`` is called in this process for ``started``
    (None), ``warnings`` (list of str), ``frames`` (frames to convert), ``progress``
    (frames done so far) and ``finished`` (the :class:`TakeOutcome`). A failing
    take does not stop the others.

    Returns:
        The outcomes, in the order the takes finished.

    Raises:
        Interrupted: ``stop`` was set (e.g. by SIGINT or SIGTERM); every worker was
            stopped and no ``OUT.partial`` is left.
    """
    if workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    context = _context()
    pending = deque(jobs)
    running: dict[str, _Worker] = {}
    outcomes: list[TakeOutcome] = []
    try:
        while pending or running:
            if stop is not None and stop.is_set():
                raise Interrupted()
            while pending and len(running) < workers:
                job = pending.popleft()
                receive, send = context.Pipe(duplex=False)
                process = context.Process(target=_work, args=(job, send, os.getpid()),
                                          name=f'convert {job.take_id}', daemon=True)
                running[job.take_id] = _Worker(job, process, receive)
                sys.stdout.flush()  # a forked child must not write this again
                sys.stderr.flush()
                with _signals_blocked():
                    process.start()
                send.close()
                on_event('started', job.take_id, None)
            waitables: dict[Any, _Worker] = {}
            for worker in running.values():
                waitables[worker.conn] = worker
                waitables[worker.process.sentinel] = worker
            for ready in multiprocessing.connection.wait(list(waitables),
                                                         timeout=STOP_POLL_INTERVAL):
                worker = waitables[ready]
                if worker.job.take_id not in running:
                    continue  # both its pipe and its sentinel were ready
                _receive(worker, on_event)
                if worker.closed:
                    worker.process.join()
                    del running[worker.job.take_id]
                    worker.conn.close()
                    outcome = worker.outcome
                    if outcome is None:
                        remove_partial(worker.job.out_path)
                        outcome = TakeOutcome(worker.job.take_id, 'failed',
                                              worker.job.out_path,
                                              error=_exit_reason(worker.process))
                    outcomes.append(outcome)
                    on_event('finished', worker.job.take_id, outcome)
    except BaseException:
        _stop(list(running.values()))
        raise
    return outcomes


def _receive(worker: _Worker, on_event: Callable[[str, str, Any], None]) -> None:
    """Every message the worker has sent so far; ``closed`` once its pipe ends."""
    while not worker.closed and worker.conn.poll():
        try:
            kind, value = worker.conn.recv()
        except (EOFError, OSError):
            worker.closed = True
            break
        if kind == 'outcome':
            worker.outcome = value
        else:
            on_event(kind, worker.job.take_id, value)
