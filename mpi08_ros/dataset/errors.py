"""The dataset layer's error family and its warnings.

Every message names the file and, where one applies, the 1-based line or the
0-based frame, in the form ``path:line: what`` or ``path: frame N: what``, so a
user can open the file at the right place.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mpi08_ros.errors import Mpi08Error


def _location(path: Path | str | None, line: int | None, frame: int | None) -> str:
    where = str(path) if path is not None else '<input>'
    if line is not None:
        where = f'{where}:{line}'
    if frame is not None:
        where = f'{where}: frame {frame}'
    return where


class DatasetError(Mpi08Error):
    """A take's file is unreadable, malformed or inconsistent.

    Attributes:
        path: the offending file (or directory).
        line: 1-based line number in a text file, if the error is on a line.
        frame: 0-based frame index, if the error concerns one frame.
        what: the plain-words description, without the location.
    """

    def __init__(
        self,
        path: Path | str | None,
        what: str,
        *,
        line: int | None = None,
        frame: int | None = None,
    ) -> None:
        self.path = Path(path) if path is not None else None
        self.line = line
        self.frame = frame
        self.what = what
        super().__init__(f'{_location(path, line, frame)}: {what}')


class MeshFormatError(DatasetError):
    """MeshModel.dat is malformed."""


class SensorFormatError(DatasetError):
    """A SensorOris*.dat file is malformed."""


class CameraFormatError(DatasetError):
    """A proj??.dat file is malformed or not a valid calibration."""


class SilhouetteError(DatasetError):
    """A silhouette .mat/.dat file is malformed or its runs do not decode."""


class DiscoveryError(DatasetError):
    """The files of a take could not be found or matched unambiguously."""


@dataclass(frozen=True)
class DatasetWarning:
    """Something suspicious that does not stop the take from being used."""

    path: Path | None
    what: str
    line: int | None = None
    frame: int | None = None

    def __str__(self) -> str:
        return f'{_location(self.path, self.line, self.frame)}: {self.what}'
