"""Output files: checked before anything is written, written atomically.

Every command that writes a file (``convert``, the node's ``record``, ``preview``,
``make_demo_take``) goes through here, so that

* an output that is, or links to, a file of the take is refused before anything
  is written (no command ever overwrites the database);
* OS problems (missing directory, a directory in the way, no permission, full
  disk) become one :class:`OutputError` naming the path;
* the file is written as ``OUT.partial`` beside ``OUT`` and renamed at the end, so
  an interrupted run never leaves a half-written ``OUT``.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from mpi08_ros.errors import OutputError

PARTIAL_SUFFIX = '.partial'


def partial_path(out_path: Path) -> Path:
    """``OUT.partial``: obviously a temporary file, and the same name on every run."""
    return out_path.with_name(out_path.name + PARTIAL_SUFFIX)


def describe_write_error(exc: OSError) -> str:
    """Plain words for an OSError while writing, with the likely cause."""
    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        reason += ' (the disk is full or a file size limit was reached)'
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        reason += ' (no permission to write there, or a read-only file system)'
    return reason


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_dev, info.st_ino


def check_output(out_path: Path, protect: Iterable[Path] = ()) -> None:
    """Refuse an output path before anything is written.

    Args:
        out_path: the file to write.
        protect: input files that must never be overwritten (a take's ``inputs``).

    Raises:
        OutputError: the path is (or links to) a protected file, names a directory,
            or its directory does not exist.
    """
    targets = {}
    for candidate in (out_path, partial_path(out_path)):
        identity = _identity(candidate)
        if identity is not None:
            targets[identity] = candidate
    if targets:
        for source in protect:
            identity = _identity(source)
            if identity in targets:
                raise OutputError(out_path, f'refusing to write {out_path}: it is (or links to) '
                                  f'the take\'s input file {source}')
    if out_path.is_dir():
        raise OutputError(out_path, f'cannot write {out_path}: it is a directory')
    if not out_path.parent.is_dir():
        raise OutputError(out_path, f'cannot write {out_path}: the directory '
                          f'{out_path.parent} does not exist')


def open_partial(out_path: Path):
    """Open ``OUT.partial`` for writing (a stale one from an interrupted run is replaced).

    Raises:
        OutputError: naming the path and the OS's reason.
    """
    try:
        return open(partial_path(out_path), 'wb')
    except OSError as exc:
        raise OutputError(out_path, f'cannot write {out_path}: '
                          f'{describe_write_error(exc)}') from None


def publish_partial(out_path: Path) -> None:
    """Move a finished ``OUT.partial`` into place as ``OUT``."""
    try:
        os.replace(partial_path(out_path), out_path)
    except OSError as exc:
        raise OutputError(out_path, f'writing {out_path} failed: '
                          f'{describe_write_error(exc)}') from exc


def remove_partial(out_path: Path) -> None:
    """Remove ``OUT.partial`` if it exists (after a failure or an interruption)."""
    try:
        partial_path(out_path).unlink()
    except FileNotFoundError:
        pass


@contextmanager
def atomic_output(out_path: Path | str, protect: Iterable[Path] = ()) -> Iterator[Path]:
    """Write one file atomically.

    It yields the ``OUT.partial`` path to write to, renames it to ``OUT`` when the block
    succeeds and removes it otherwise.

    Raises:
        OutputError: a refused path (see :func:`check_output`) or a failed write.
    """
    out_path = Path(out_path)
    check_output(out_path, protect)
    open_partial(out_path).close()  # reports a missing permission before the work
    try:
        yield partial_path(out_path)
        publish_partial(out_path)
    except OSError as exc:
        remove_partial(out_path)
        raise OutputError(out_path, f'writing {out_path} failed: '
                          f'{describe_write_error(exc)}') from None
    except BaseException:
        remove_partial(out_path)
        raise


def output_directory(path: Path) -> Path:
    """An output directory (``convert --all -o``).

    It is an existing directory, or a new one made in an existing directory.

    Raises:
        OutputError: ``path`` is a file, its parent is missing, or it cannot be made.
    """
    if path.is_dir():
        return path
    if path.exists():
        raise OutputError(path, f'cannot write to {path}: with --all, -o names a directory')
    if not path.parent.is_dir():
        raise OutputError(path, f'cannot create {path}: the directory {path.parent} does not '
                          f'exist')
    try:
        path.mkdir()
    except OSError as exc:
        raise OutputError(path, f'cannot create {path}: {describe_write_error(exc)}') from None
    return path
