"""The playback node's configuration: its parameters, read once into a typed value.

Pure Python. The parameters are :data:`mpi08_ros.options.PLAYBACK_PARAMETERS`; the
node declares them, reads their values and calls :func:`config_from_values`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from mpi08_ros.options import (
    COMPRESSED,
    DISABLE_KEYBOARD_CONTROLS,
    END_FRAME,
    LOOP,
    PACE_TIMEOUT,
    PACE_TOPIC,
    PLAYBACK_OPTIONS,
    PLAYBACK_PARAMETERS,
    PROGRESS,
    PUBLISH_CLOCK,
    RATE,
    RECORD,
    RECORD_COMPRESSION,
    RECORD_IMAGES,
    START_FRAME,
    START_PAUSED,
    TAKE_DIR,
    TAKE_OPTIONS,
    WAIT_FOR_SUBSCRIBERS,
    WAIT_FOR_SUBSCRIBERS_TIMEOUT,
    StreamOptions,
    TakeOptions,
)

PARAMETERS = {option.name: option for option in PLAYBACK_PARAMETERS}


@dataclass(frozen=True)
class PlaybackConfig:
    """The node's configuration (each field's meaning is its option's help).

    Attributes:
        take_dir: take folder or database root ('' = the built-in demo take).
        take: how the take is found and read.
        stream: how its topics are named and offered.
    """

    take_dir: str = TAKE_DIR.default
    take: TakeOptions = field(default_factory=TakeOptions)
    stream: StreamOptions = field(default_factory=StreamOptions)
    rate: float = RATE.default
    loop: bool = LOOP.default
    start_frame: int = START_FRAME.default
    end_frame: int = END_FRAME.default
    start_paused: bool = START_PAUSED.default
    publish_clock: bool = PUBLISH_CLOCK.default
    record: str = RECORD.default
    record_compression: str = RECORD_COMPRESSION.default
    wait_for_subscribers: int = WAIT_FOR_SUBSCRIBERS.default
    wait_for_subscribers_timeout: float = WAIT_FOR_SUBSCRIBERS_TIMEOUT.default
    topics: tuple[str, ...] = ()
    exclude_topics: tuple[str, ...] = ()
    pace_topic: str = PACE_TOPIC.default
    pace_timeout: float = PACE_TIMEOUT.default
    disable_keyboard_controls: bool = DISABLE_KEYBOARD_CONTROLS.default
    progress: bool = PROGRESS.default
    compressed: bool = COMPRESSED.default
    record_images: str = RECORD_IMAGES.default


def config_from_values(values: Mapping[str, Any]) -> PlaybackConfig:
    """A validated config from parameter values.

    Missing ones take their defaults; names that are not playback parameters, such as
    ``use_sim_time``, are ignored.

    Raises:
        OptionError: naming the first parameter whose value is not allowed.
    """
    checked = {name: PARAMETERS[name].check(value) for name, value in values.items()
               if name in PARAMETERS}
    own = {option.name: checked[option.name] for option in PLAYBACK_OPTIONS
           if option.name in checked}
    config = PlaybackConfig(take_dir=checked.get('take_dir', TAKE_DIR.default),
                            take=TakeOptions.from_values(checked),
                            stream=StreamOptions.from_values(checked), **own)
    if config.end_frame != -1 and config.end_frame < config.start_frame:
        raise END_FRAME.error(f'{config.end_frame} is before start_frame {config.start_frame}')
    return config


def _parameter_value(value: Any) -> Any:
    """A config value as a ROS parameter holds it (None -> '', paths -> str, lists)."""
    if value is None:
        return ''
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return [_parameter_value(v) for v in value]
    return value


def config_values(config: PlaybackConfig) -> dict[str, Any]:
    """The parameter values of a config: the inverse of :func:`config_from_values`."""
    values: dict[str, Any] = {'take_dir': config.take_dir}
    for option in TAKE_OPTIONS:
        values[option.name] = _parameter_value(getattr(config.take, option.name))
    for item in fields(config.stream):
        values[item.name] = getattr(config.stream, item.name)
    for option in PLAYBACK_OPTIONS:
        values[option.name] = _parameter_value(getattr(config, option.name))
    return values
