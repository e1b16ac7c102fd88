"""Every take under a directory, listed from the files' headers (no runs, no quaternions).

A listing answers "which takes, how long, which views, what rate" for a whole
database in a fraction of a second: each take's files are found once (one scan
of the root), then only the silhouette headers (``frameHeight``, ``frameWidth``,
``nframes``, ``samplingRate``) and the sensor file's first line (``Numframes``)
are read. The numbers follow :func:`~mpi08_ros.dataset.open_take`'s rules (the
shortest stream, the first view's ``samplingRate``) but trust the headers: only
``open_take`` checks them against the data.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mpi08_ros.dataset.discovery import Inventory, scan
from mpi08_ros.dataset.errors import DatasetWarning
from mpi08_ros.dataset.sensors import read_sensor_header
from mpi08_ros.dataset.silhouettes import read_silhouette_header
from mpi08_ros.dataset.take import DEFAULT_FPS, Take, common_length, select_files, selected_views
from mpi08_ros.errors import Mpi08Error
from mpi08_ros.options import TakeOptions


@dataclass(frozen=True)
class TakeListing:
    """One take as its headers describe it.

    Attributes:
        take: ``<actor>_<seq>_<take>``.
        actor, sequence, take_number: its components.
        frames: the take's length (the shortest stream), None if it could not be read.
        fps: frames per second.
        views: the views that would be read.
        image_size: (width, height) in pixels of the first view.
        error: why the take's files could not be found or their headers read.
    """

    take: str
    actor: str
    sequence: str
    take_number: str
    frames: int | None = None
    fps: float | None = None
    views: tuple[int, ...] = ()
    image_size: tuple[int, int] | None = None
    error: Mpi08Error | None = None

    @classmethod
    def of(cls, take: Take) -> TakeListing:
        """The listing of a take that was read (its numbers checked against the data)."""
        files = take.files
        return cls(take=take.take_id, actor=files.actor, sequence=files.sequence,
                   take_number=files.take, frames=take.num_frames, fps=take.fps,
                   views=take.views, image_size=take.image_size())

    def as_dict(self, describe=str) -> dict[str, Any]:
        """The listing as a JSON-ready dict.

        Its keys are ``take``, ``actor``, ``sequence``, ``take_number``, then either
        ``frames``, ``fps``, ``duration_s``, ``views``, ``image_size`` or ``error``
        (the error as ``describe`` words it).
        """
        out: dict[str, Any] = {'take': self.take, 'actor': self.actor,
                               'sequence': self.sequence, 'take_number': self.take_number}
        if self.error is not None:
            out['error'] = describe(self.error)
            return out
        assert self.frames is not None and self.fps is not None and self.image_size
        out.update(frames=self.frames, fps=self.fps, duration_s=self.frames / self.fps,
                   views=list(self.views), image_size=list(self.image_size))
        return out


def take_listing(inventory: Inventory, take_id: str,
                 options: TakeOptions | None = None) -> TakeListing:
    """One take of an inventory, from its headers.

    Raises:
        DatasetError: the take's files cannot be found or their headers read.
        OptionError: ``options`` do not fit the take (e.g. an unknown view).
    """
    options = replace(options or TakeOptions(), take=take_id)
    files = select_files(inventory, options)
    views = selected_views(files, options.views, inventory.root)
    headers = {view: read_silhouette_header(files.silhouettes[view]) for view in views}
    sensor_path = files.sensors[options.orientations]
    sensor_frames, _ = read_sensor_header(sensor_path)
    counts = {f'view {view}': header.num_frames for view, header in headers.items()}
    counts[sensor_path.name] = sensor_frames
    warnings: list[DatasetWarning] = []  # open_take reports them
    frames = common_length(counts, sensor_path, inventory.root, warnings)
    first = headers[views[0]]
    return TakeListing(take=files.take_id, actor=files.actor, sequence=files.sequence,
                       take_number=files.take, frames=frames,
                       fps=float(options.fps or first.sampling_rate or DEFAULT_FPS),
                       views=tuple(views), image_size=(first.width, first.height))


def list_takes(root: Path | str, options: TakeOptions | None = None) -> list[TakeListing]:
    """Every take the silhouette files under ``root`` name, sorted by take id.

    A take whose files cannot be found or read is listed with its ``error``.

    Raises:
        DiscoveryError: ``root`` cannot be searched.
    """
    return take_listings(scan(root), options)


def take_listings(inventory: Inventory, options: TakeOptions | None = None
                  ) -> list[TakeListing]:
    """:func:`list_takes` of an inventory already made."""
    names = {name.take_id: name for _, name in inventory.silhouettes}
    listings = []
    for take_id in inventory.take_ids():
        try:
            listings.append(take_listing(inventory, take_id, options))
        except Mpi08Error as exc:
            name = names[take_id]
            listings.append(TakeListing(take=take_id, actor=name.actor, sequence=name.sequence,
                                        take_number=name.take, error=exc))
    return listings
