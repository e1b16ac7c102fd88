"""The playback node's parameters, read once into a typed, validated config.

Pure Python: the node turns :data:`PARAMETERS` into declared ROS parameters
with descriptors and ranges, reads them, and calls :func:`config_from_values`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

ORIENTATIONS = ('calibrated', 'global', 'aligned')
RLE_ORDERS = ('column', 'row')
RLE_LAYOUTS = ('auto', 'A', 'B', 'C')
UP_AXES = ('y', 'z')
LENGTH_UNITS = ('auto', 'm', 'cm', 'mm')
COMPRESSIONS = ('zstd', 'lz4', 'none')


class ConfigError(ValueError):
    """A parameter value is not allowed; the message names the parameter."""

    def __init__(self, name: str, message: str) -> None:
        self.name = name
        super().__init__(f'parameter {name}: {message}')


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: name, default, meaning, and what values are allowed."""

    name: str
    default: Any
    description: str
    kind: str  # 'string' | 'bool' | 'int' | 'double' | 'int_array' | 'string_array'
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    dynamic: bool = False  # may change while running


PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('take_dir', '', 'take folder or MPI08 database root; empty = the built-in '
                  'demo take (written to a cache directory)', 'string'),
    ParameterSpec('take', '', 'take selector <actor>_<seq>_<take> when take_dir holds several',
                  'string'),
    ParameterSpec('orientations', 'calibrated', 'IMU variant: calibrated (SensorOrisTaSa), '
                  'global (SensorOrisTaSaOnlyGlobal) or aligned (SensorOrisTa)', 'string',
                  choices=ORIENTATIONS),
    ParameterSpec('views', [], 'views to publish; empty = every calibrated view', 'int_array'),
    ParameterSpec('rate', 1.0, 'playback speed factor (1.0 = 40 fps for MPI08)', 'double',
                  minimum=0.001, maximum=1000.0, dynamic=True),
    ParameterSpec('loop', False, 'restart at start_frame after end_frame', 'bool'),
    ParameterSpec('start_frame', 0, 'first frame to play (0-based)', 'int', minimum=0,
                  maximum=2**31 - 1),
    ParameterSpec('end_frame', -1, 'last frame to play, inclusive; -1 = the last', 'int',
                  minimum=-1, maximum=2**31 - 1),
    ParameterSpec('start_paused', False, 'start paused (resume or step with the services)',
                  'bool'),
    ParameterSpec('publish_clock', False, 'publish /clock with the dataset time', 'bool'),
    ParameterSpec('qos_depth', 100, 'history depth of the per-frame topics (reliable)', 'int',
                  minimum=1, maximum=100_000),
    ParameterSpec('rle_order', 'column', 'pixel order of the silhouette runs', 'string',
                  choices=RLE_ORDERS),
    ParameterSpec('rle_layout', 'auto', 'run-length layout (auto-detected per file)', 'string',
                  choices=RLE_LAYOUTS),
    ParameterSpec('up_axis', 'y', 'world up axis handed to ROS: y as stored, z (REP-103)',
                  'string', choices=UP_AXES),
    ParameterSpec('length_unit', 'auto', 'length unit of the mesh and calibration', 'string',
                  choices=LENGTH_UNITS),
    ParameterSpec('world_frame', 'mpi08_world', 'frame id of world-referenced messages',
                  'string'),
    ParameterSpec('record', '', "write the published stream to this MCAP file ('' = off)",
                  'string'),
    ParameterSpec('record_compression', 'zstd', 'chunk compression of the recording', 'string',
                  choices=COMPRESSIONS),
    ParameterSpec('wait_for_subscribers', 0, 'hold the first frame until this many '
                  'subscribers match the first silhouette topic (0 = off)', 'int', minimum=0,
                  maximum=10_000),
    ParameterSpec('wait_for_subscribers_timeout', 30.0, 'seconds to wait for them before '
                  'starting anyway', 'double', minimum=0.0, maximum=86_400.0),
    ParameterSpec('mesh_file', '', 'override: the MeshModel.dat to use', 'string'),
    ParameterSpec('sensor_file', '', 'override: the SensorOris*.dat to use', 'string'),
    ParameterSpec('projection_dir', '', 'override: directory of proj??.dat files', 'string'),
    ParameterSpec('silhouette_files', [], 'override: the silhouette files to use',
                  'string_array'),
)
SPECS = {spec.name: spec for spec in PARAMETERS}


@dataclass(frozen=True)
class PlaybackConfig:
    """The node's configuration (see :data:`PARAMETERS` for each field's meaning)."""

    take_dir: str = ''
    take: str = ''
    orientations: str = 'calibrated'
    views: tuple[int, ...] = ()
    rate: float = 1.0
    loop: bool = False
    start_frame: int = 0
    end_frame: int = -1
    start_paused: bool = False
    publish_clock: bool = False
    qos_depth: int = 100
    rle_order: str = 'column'
    rle_layout: str = 'auto'
    up_axis: str = 'y'
    length_unit: str = 'auto'
    world_frame: str = 'mpi08_world'
    record: str = ''
    record_compression: str = 'zstd'
    wait_for_subscribers: int = 0
    wait_for_subscribers_timeout: float = 30.0
    mesh_file: str = ''
    sensor_file: str = ''
    projection_dir: str = ''
    silhouette_files: tuple[str, ...] = ()


def check_value(name: str, value: Any) -> Any:
    """Validate one parameter value; returns it normalised, raises ConfigError."""
    spec = SPECS[name]
    if spec.kind == 'double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(name, f'expected a number, got {value!r}')
        value = float(value)
        if value != value:  # NaN
            raise ConfigError(name, 'must be a number, not NaN')
    elif spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(name, f'expected an integer, got {value!r}')
    elif spec.kind == 'bool' and not isinstance(value, bool):
        raise ConfigError(name, f'expected true or false, got {value!r}')
    elif spec.kind == 'string' and not isinstance(value, str):
        raise ConfigError(name, f'expected a string, got {value!r}')
    elif spec.kind in ('int_array', 'string_array'):
        value = tuple(value)
    if spec.choices and value not in spec.choices:
        raise ConfigError(name, f'{value!r} is not one of {", ".join(spec.choices)}')
    if spec.minimum is not None and value < spec.minimum:
        if name == 'rate':
            raise ConfigError(name, f'must be > 0, got {value:g}')
        raise ConfigError(name, f'must be >= {spec.minimum:g}, got {value}')
    if spec.maximum is not None and value > spec.maximum:
        raise ConfigError(name, f'must be <= {spec.maximum:g}, got {value}')
    if name == 'views' and any(v < 0 for v in value):
        raise ConfigError(name, f'view numbers are not negative, got {list(value)}')
    return value


def config_from_values(values: dict[str, Any]) -> PlaybackConfig:
    """A validated config from parameter values (missing ones take the defaults)."""
    known = {f.name for f in fields(PlaybackConfig)}
    checked = {name: check_value(name, value) for name, value in values.items() if name in known}
    config = replace(PlaybackConfig(), **checked)
    if config.end_frame != -1 and config.end_frame < config.start_frame:
        raise ConfigError('end_frame', f'{config.end_frame} is before start_frame '
                          f'{config.start_frame}')
    return config
