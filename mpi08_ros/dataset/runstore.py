"""Every frame's run lengths of one silhouette file, in bounded memory.

Runs are kept as int32 (a few KB per frame). Up to a small budget they stay in
memory; beyond it they move to an anonymous temporary file and are read back
one frame at a time, so a long take costs disk, not RAM.
"""

from __future__ import annotations

import os
import tempfile
from typing import IO

import numpy as np

#: Run bytes kept in memory per file before spilling to a temporary file.
MAX_RESIDENT_BYTES = 4 << 20


class RunStore:
    """Append-only store of per-frame int32 streams with random access by frame."""

    def __init__(self, budget: int | None = None) -> None:
        self._budget = MAX_RESIDENT_BYTES if budget is None else budget
        self._offsets = [0]  # in int32 elements
        self._resident: list[np.ndarray] | None = []
        self._resident_bytes = 0
        self._file: IO[bytes] | None = None

    def __len__(self) -> int:
        return len(self._offsets) - 1

    @property
    def spilled(self) -> bool:
        """True once the runs live in a temporary file."""
        return self._file is not None

    def append(self, stream: np.ndarray) -> None:
        """Store one frame's stream (values must fit int32)."""
        data = np.ascontiguousarray(stream, dtype=np.int32)
        self._offsets.append(self._offsets[-1] + data.size)
        if self._file is None:
            assert self._resident is not None
            self._resident.append(data)
            self._resident_bytes += data.nbytes
            if self._resident_bytes > self._budget:
                self._spill()
        else:
            self._file.write(data.data)

    def extend(self, values: np.ndarray, offsets: np.ndarray) -> None:
        """Store many frames at once.

        Frame k's stream is ``values[offsets[k]:offsets[k + 1]]`` (values must fit int32;
        ``offsets[0]`` is 0).
        """
        data = np.ascontiguousarray(values, dtype=np.int32)
        base = self._offsets[-1]
        bounds = offsets.tolist()
        self._offsets.extend(base + bound for bound in bounds[1:])
        if self._file is None:
            assert self._resident is not None
            self._resident.extend(data[a:b] for a, b in zip(bounds, bounds[1:]))
            self._resident_bytes += data.nbytes
            if self._resident_bytes > self._budget:
                self._spill()
        else:
            self._file.write(data.data)

    def _spill(self) -> None:
        self._file = tempfile.TemporaryFile(prefix='mpi08_runs_')
        assert self._resident is not None
        if self._resident:
            self._file.write(np.concatenate(self._resident).data)
        self._resident = None

    def finish(self) -> None:
        """No more appends; make the file readable by :meth:`get`."""
        if self._file is not None:
            self._file.flush()

    def get(self, frame: int) -> np.ndarray:
        """The int32 stream of one frame."""
        if self._file is None:
            assert self._resident is not None
            return self._resident[frame]
        start, end = self._offsets[frame], self._offsets[frame + 1]
        data = os.pread(self._file.fileno(), (end - start) * 4, start * 4)
        return np.frombuffer(data, dtype=np.int32)
