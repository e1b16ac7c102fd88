"""Every user-facing option, defined once: name, type, default, allowed values, help.

The playback node declares its ROS parameters from these :class:`Option` s, the
commands build their flags from them, and :class:`TakeOptions` and
:class:`StreamOptions` take their defaults and their validation from them, so an
option's values and default are written in exactly one place.

No allowed value is a word that YAML reads as a bool or a number: ROS parses
``-p name:=value`` as YAML, so ``-p up_axis:=y`` would arrive as ``true``.

Pure Python (no ROS, no numpy): every layer imports it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from mpi08_ros.errors import OptionError

#: Option kinds, named as ROS parameter types are.
KINDS = ('string', 'bool', 'int', 'double', 'int_array', 'string_array')

#: Metres per length unit; the keys are the ``length_unit`` values besides ``auto``.
LENGTH_SCALES = {'m': 1.0, 'cm': 0.01, 'mm': 0.001}
#: RLE layouts and pixel orders (see :mod:`mpi08_ros.dataset.rle`).
RLE_LAYOUTS = ('A', 'B', 'C')
RLE_ORDERS = ('column', 'row')


def describe_value(value: Any) -> str:
    """A received value as a user would have typed it, for messages."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(describe_value(v) for v in value) + ']'
    return repr(value)


@dataclass(frozen=True)
class Option:
    """One option of the node, the commands or the Python API.

    Attributes:
        name: snake_case name: the ROS parameter, the keyword argument, and (with
            dashes) the command-line flag.
        kind: one of :data:`KINDS`.
        default: the value when not given ('' and [] mean "not set" for paths and
            lists).
        help: one line, for ``--help``, parameter descriptors and the README.
        choices: the allowed values of a string option (empty: any string).
        minimum, maximum: inclusive bounds of a number.
        dynamic: may change while the node runs (``ros2 param set``).
        pattern: a regular expression a string value must match in full.
        metavar: what one value of an array option is, for ``--help`` (``VIEW``).
        per_sensor: an array with one entry per sensor, where '' is an entry of its own
            (that sensor is not scored) rather than nothing.
    """

    name: str
    kind: str
    default: Any
    help: str
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    dynamic: bool = False
    pattern: str | None = None
    metavar: str | None = None
    per_sensor: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'option {self.name}: unknown kind {self.kind!r}')

    @property
    def flag(self) -> str:
        """The command-line flag, ``--up-axis``."""
        return '--' + self.name.replace('_', '-')

    def error(self, problem: str) -> OptionError:
        """An OptionError naming this option."""
        return OptionError(self.name, problem)

    def check(self, value: Any) -> Any:
        """``value`` validated and normalised (lists become tuples, ints floats for doubles).

        Raises:
            OptionError: a value the option does not allow (names the option).
        """
        if self.choices and not isinstance(value, str):
            hint = (' (YAML read the value as a bool: a bare y, yes, on or true is true; '
                    'give one of the words above)' if isinstance(value, bool) else '')
            raise self.error(f'expected one of {", ".join(self.choices)}, got '
                             f'{describe_value(value)}{hint}')
        value = self._check_type(value)
        if self.choices and value not in self.choices:
            raise self.error(f'{value!r} is not one of {", ".join(self.choices)}')
        if self.pattern is not None and not re.fullmatch(self.pattern, value):
            raise self.error(f'{value!r} is not allowed ({self.help})')
        numbers = value if self.kind == 'int_array' else (value,)
        for number in numbers if self.kind in ('int', 'double', 'int_array') else ():
            if self.minimum is not None and number < self.minimum:
                raise self.error(f'must be >= {self.minimum:g}, got {describe_value(value)}')
            if self.maximum is not None and number > self.maximum:
                raise self.error(f'must be <= {self.maximum:g}, got {describe_value(value)}')
        return value

    def _check_type(self, value: Any) -> Any:
        kind = self.kind
        if kind == 'double':
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.error(f'expected a number, got {describe_value(value)}')
            if math.isnan(value):
                raise self.error('expected a number, got NaN')
            return float(value)
        if kind == 'int':
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.error(f'expected an integer, got {describe_value(value)}')
            return value
        if kind == 'bool':
            if not isinstance(value, bool):
                raise self.error(f'expected true or false, got {describe_value(value)}')
            return value
        if kind == 'string':
            if not isinstance(value, str):
                raise self.error(f'expected a string, got {describe_value(value)}')
            return value
        element, what = (int, 'integers') if kind == 'int_array' else (str, 'strings')
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise self.error(f'expected a list of {what}, got {describe_value(value)}')
        items = tuple(value)
        if any(isinstance(v, bool) or not isinstance(v, element) for v in items):
            raise self.error(f'expected a list of {what}, got {describe_value(items)}')
        return items


# --- the options ------------------------------------------------------------------------

TAKE_DIR = Option('take_dir', 'string', '', 'take folder or MPI08 database root; empty = the '
                  'built-in demo take (written once to a cache directory)')
TAKE = Option('take', 'string', '', 'take selector <actor>_<seq>_<take> when the directory '
              'holds several')
ORIENTATIONS = Option('orientations', 'string', 'calibrated', 'IMU variant: calibrated '
                      '(SensorOrisTaSa), global (SensorOrisTaSaOnlyGlobal) or aligned '
                      '(SensorOrisTa)', choices=('calibrated', 'global', 'aligned'))
VIEWS = Option('views', 'int_array', [], 'views to use; empty = every calibrated view',
               minimum=0, metavar='VIEW')
RLE_ORDER = Option('rle_order', 'string', 'auto', 'pixel order of the silhouette runs: auto '
                   '(the order in which silhouettes and calibration agree; column if neither '
                   'clearly does), column (MATLAB img(:)) or row', choices=('auto',) + RLE_ORDERS)
RLE_LAYOUT = Option('rle_layout', 'string', 'auto', 'run-length layout: auto (detected per '
                    'file), A, B or C', choices=('auto',) + RLE_LAYOUTS)
LENGTH_UNIT = Option('length_unit', 'string', 'auto', 'length unit of the mesh and calibration: '
                     'auto (from the mesh size), m, cm or mm', choices=('auto', *LENGTH_SCALES))
UP_AXIS = Option('up_axis', 'string', 'z_up', 'world handed to ROS: z_up (REP-103: the '
                 'database\'s y axis becomes z, +90 degrees about x) or y_up (as stored)',
                 choices=('z_up', 'y_up'))
#: A ROS name token: letters, digits and single underscores, starting with a letter.
NAME_TOKEN = r'[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*'
SENSOR_NAMES = Option('sensor_names', 'string_array', [], 'the sensors\' names in file order '
                      '(topics mpi08/imu/<name>); empty = left_shin, right_shin, upper_back, '
                      'left_hand, right_hand for MPI08\'s five sensors, else the file\'s labels',
                      metavar='NAME')
MESH_FILE = Option('mesh_file', 'string', '', 'override: the MeshModel.dat to use')
SENSOR_FILE = Option('sensor_file', 'string', '', 'override: the SensorOris*.dat to use')
PROJECTION_DIR = Option('projection_dir', 'string', '', 'override: directory of proj??.dat '
                        'files')
SILHOUETTE_FILES = Option('silhouette_files', 'string_array', [], 'override: the silhouette '
                          'files to use', metavar='FILE')

FRAME_PREFIX = Option('frame_prefix', 'string', 'mpi08_', 'prefix of every frame id: '
                      '<prefix>world, <prefix>cam<NN>_optical, <prefix>imu_<sensor>; letters, '
                      'digits and _, ending in _ (or empty)',
                      pattern=r'(?:[A-Za-z][A-Za-z0-9_]*_)?')
WORLD_FRAME = Option('world_frame', 'string', '', 'frame id of the world alone (e.g. map); '
                     'empty = <prefix>world', pattern=r'(?:[A-Za-z_][A-Za-z0-9_/]*)?')
IMU_TF = Option('imu_tf', 'bool', True, 'publish and record /tf: world -> each IMU frame, per '
                'frame')
QOS_DEPTH = Option('qos_depth', 'int', 100, 'history depth of the per-frame topics (reliable; '
                   'images: at most 10)',
                   minimum=1, maximum=100_000)

RATE = Option('rate', 'double', 1.0, 'playback speed factor (1.0 = the take\'s frame rate, 40 '
              'fps for MPI08)', minimum=0.001, maximum=1000.0, dynamic=True)
LOOP = Option('loop', 'bool', False, 'start over at start_frame after end_frame')
START_FRAME = Option('start_frame', 'int', 0, 'first frame to play (0-based)', minimum=0,
                     maximum=2**31 - 1)
END_FRAME = Option('end_frame', 'int', -1, 'last frame to play, inclusive; -1 = the last',
                   minimum=-1, maximum=2**31 - 1)
START_PAUSED = Option('start_paused', 'bool', False, 'start paused (resume, step, seek or '
                      'burst with the services, the command topics or the keys)')
PUBLISH_CLOCK = Option('publish_clock', 'bool', False, 'publish /clock with the dataset time')
RECORD = Option('record', 'string', '', "write the published stream to this MCAP file "
                "('' = off)")
COMPRESSION = Option('compression', 'string', 'zstd', 'MCAP chunk compression',
                     choices=('zstd', 'lz4', 'none'))
RECORD_COMPRESSION = Option('record_compression', 'string', COMPRESSION.default,
                            'chunk compression of the recording', choices=COMPRESSION.choices)
WAIT_FOR_SUBSCRIBERS = Option(
    'wait_for_subscribers', 'int', 0, 'hold the first frame until this many subscriptions '
    'are matched, counted over all per-frame topics (a subscriber of N topics counts N), and '
    'with pace_topic until a publisher of it is matched too; 0 = off', minimum=0,
    maximum=1_000_000)
WAIT_FOR_SUBSCRIBERS_TIMEOUT = Option('wait_for_subscribers_timeout', 'double', 30.0,
                                      'seconds to wait for them before starting anyway',
                                      minimum=0.0, maximum=86_400.0)

DISABLE_KEYBOARD_CONTROLS = Option(
    'disable_keyboard_controls', 'bool', False, 'no keys on a terminal (space pauses, arrows '
    'step and change the rate, Home seeks to start_frame); keys are only read when stdin is the '
    'terminal in the foreground')
PROGRESS = Option('progress', 'bool', True, 'on a terminal, one status line on stderr, '
                  'rewritten at most 4 times a second (never in logs that are not a terminal)')
#: A ROS topic name (relative, absolute or private), as pace_topic takes it.
TOPIC_NAME = r'(?:~/)?/?[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)*'
PACE_TOPIC = Option('pace_topic', 'string', '', 'lock-step: publish frame f+1 only after a '
                    'std_msgs/msg/Header with frame f\'s stamp arrives on this topic (a tracker '
                    'echoes each frame\'s header when done), or after pace_timeout; rate stays '
                    'the upper bound; empty = off', pattern=f'(?:{TOPIC_NAME})?')
PACE_TIMEOUT = Option('pace_timeout', 'double', 5.0, 'seconds to wait for a frame\'s echo on '
                      'pace_topic before going on (counted, warned once)', minimum=0.001,
                      maximum=86_400.0)
TOPICS = Option('topics', 'string_array', [], 'only the topics matching one of these glob '
                'patterns over their names (e.g. mpi08/imu/*, mpi08/cam0[0-3]/*, /tf), as ros2 '
                'bag play --topics; empty = all', metavar='PATTERN')
EXCLUDE_TOPICS = Option('exclude_topics', 'string_array', [], 'none of the topics matching one '
                        'of these glob patterns (applied after topics)', metavar='PATTERN')

#: Which image topics a recording or conversion holds (image_transport's names).
IMAGE_CHOICES = ('raw', 'compressed', 'both')
COMPRESSED = Option('compressed', 'bool', True, 'offer each view\'s silhouette also as '
                    'mpi08/cam<NN>/silhouette/compressed (sensor_msgs/CompressedImage, PNG, as '
                    'image_transport\'s compressed transport), encoded only while read or '
                    'recorded')
RECORD_IMAGES = Option('record_images', 'string', 'raw', 'which silhouettes the recording '
                       'holds: raw (sensor_msgs/Image), compressed (CompressedImage, PNG) or '
                       'both', choices=IMAGE_CHOICES)
IMAGES = Option('images', 'string', 'raw', 'which silhouettes the MCAP file holds: raw '
                '(sensor_msgs/Image), compressed (CompressedImage, PNG, for tools that only '
                'show compressed images) or both', choices=IMAGE_CHOICES)

#: ``preview``: the frame to draw (None = the middle frame; checked against the take
#: when it is open, so that a negative frame and one past the end are the same error).
FRAME = Option('frame', 'int', None, 'frame to draw (0-based); default: the middle frame',
               minimum=0, maximum=2**31 - 1)

# The visual_hull node (mpi08_ros.ros.sync): its own parameters beside
# WAIT_FOR_SUBSCRIBERS_TIMEOUT. ``views``, ``qos_depth`` and ``wait_for_subscribers`` mean
# there what they mean for a subscriber, so they are options of their own with the playback
# options' names.
VOXEL_SIZE = Option('voxel_size', 'double', 0.02, 'edge of the hull\'s voxels, metres',
                    minimum=0.001, maximum=1.0)
HULL_VIEWS = Option('views', 'int_array', [], 'views to carve from (mpi08/cam<NN>/...); empty = '
                    'every view whose silhouette, camera_info and pose topics are found',
                    minimum=0, metavar='VIEW')
BOX_SIZE = Option('box_size', 'double', 0.0, 'edge of the carving cube, metres, centred where '
                  'the cameras\' optical axes meet; 0 = twice the largest side of the latched '
                  'mpi08/mesh', minimum=0.0, maximum=1000.0)
HULL_QOS_DEPTH = Option('qos_depth', 'int', QOS_DEPTH.default, 'history depth of the '
                        'camera subscriptions and of mpi08/visual_hull, and the most frames '
                        'kept waiting for a view\'s message', minimum=1, maximum=100_000)
HULL_WAIT_FOR_SUBSCRIBERS = Option(
    'wait_for_subscribers', 'int', 0, 'subscribe to the cameras only once this many '
    'subscriptions are matched on mpi08/visual_hull; 0 = at once', minimum=0, maximum=1_000_000)

# The evaluate node and command (mpi08_ros.scoring): the take options as playback has them,
# and these.
SENSOR_FRAMES = Option('sensor_frames', 'string_array', [], 'the tracker\'s TF child frame of '
                       'each sensor, in sensor order (its bone\'s frame); \'\' = that sensor is '
                       'not scored; empty = <frame_prefix>trk_<sensor> for every sensor',
                       metavar='FRAME', per_sensor=True)
POSE_TOPICS = Option('pose_topics', 'string_array', [], 'instead of /tf: one '
                     'geometry_msgs/msg/PoseStamped topic per sensor, in sensor order, with the '
                     'tracker\'s orientation of its bone (\'\' = not scored)', metavar='TOPIC',
                     per_sensor=True)
REFERENCE_FRAME = Option('reference_frame', 'string', '', 'the frame the tracker\'s bone '
                         'orientations are given in (the parent of its TF transforms); empty = '
                         'the stream\'s world frame', pattern=r'(?:[A-Za-z_][A-Za-z0-9_/]*)?')
ALIGN = Option('align', 'string', 'none', 'none: compare as given (the tracker uses MPI08\'s '
               'skeleton and world); offset: per sensor one constant rotation between the '
               'tracker\'s bone frame and the sensor, estimated over the scored frames and '
               'reported', choices=('none', 'offset'))
FAILURE_DEG = Option('failure_deg', 'double', 30.0, 'a frame whose error exceeds this (degrees) '
                     'is a failure; the report lists the runs of failed frames', minimum=0.0,
                     maximum=180.0)
CLOUD_TOPIC = Option('cloud_topic', 'string', '', 'the tracker\'s body as '
                     'sensor_msgs/msg/PointCloud2 (x, y, z float32, world frame of the stream, '
                     'metres), scored against the silhouettes; empty = none',
                     pattern=f'(?:{TOPIC_NAME})?')
MESH_TOPIC = Option('mesh_topic', 'string', '', 'the tracker\'s body as a '
                    'visualization_msgs/msg/Marker TRIANGLE_LIST (world frame, metres), scored '
                    'against the silhouettes; empty = none', pattern=f'(?:{TOPIC_NAME})?')
IOU_STEP = Option('iou_step', 'int', 2, 'silhouette scores sample every n-th pixel row and '
                  'column (1 = every pixel; the cost falls by n^2)', minimum=1, maximum=64)
REPORT = Option('report', 'string', '', 'write the report (JSON) to this file at the end; '
                'empty = none')
PLOT = Option('plot', 'string', '', 'write one PNG of the errors over the frames (failure runs '
              'shaded) and of the mean IoU to this file at the end; empty = none')

#: Python API only: a frame-rate override (None = the files' samplingRate).
FPS = Option('fps', 'double', None, 'frames per second (default: the files\' samplingRate)',
             minimum=1e-6)

#: How a take is found and read: the fields of :class:`TakeOptions` (besides ``fps``).
TAKE_OPTIONS: tuple[Option, ...] = (TAKE, ORIENTATIONS, VIEWS, RLE_ORDER, RLE_LAYOUT,
                                    LENGTH_UNIT, UP_AXIS, SENSOR_NAMES, MESH_FILE, SENSOR_FILE,
                                    PROJECTION_DIR, SILHOUETTE_FILES)
#: How a take's topics are named and offered: the fields of :class:`StreamOptions`.
STREAM_OPTIONS: tuple[Option, ...] = (FRAME_PREFIX, WORLD_FRAME, IMU_TF, QOS_DEPTH)
#: The node's own options, besides the take's and the stream's.
PLAYBACK_OPTIONS: tuple[Option, ...] = (RATE, LOOP, START_FRAME, END_FRAME, START_PAUSED,
                                        PUBLISH_CLOCK, RECORD, RECORD_COMPRESSION,
                                        WAIT_FOR_SUBSCRIBERS, WAIT_FOR_SUBSCRIBERS_TIMEOUT,
                                        TOPICS, EXCLUDE_TOPICS, PACE_TOPIC, PACE_TIMEOUT,
                                        DISABLE_KEYBOARD_CONTROLS, PROGRESS, COMPRESSED,
                                        RECORD_IMAGES)
#: Every ROS parameter of the playback node, in the order ``--help`` lists them.
PLAYBACK_PARAMETERS: tuple[Option, ...] = ((TAKE_DIR,) + TAKE_OPTIONS + STREAM_OPTIONS +
                                           PLAYBACK_OPTIONS)
#: What the evaluate node and command score, and how (besides the take's options).
EVALUATE_OPTIONS: tuple[Option, ...] = (SENSOR_FRAMES, POSE_TOPICS, REFERENCE_FRAME, ALIGN,
                                        FAILURE_DEG, CLOUD_TOPIC, MESH_TOPIC, IOU_STEP, REPORT,
                                        PLOT)
#: Every ROS parameter of the evaluate node: the take as playback reads it, then these.
EVALUATE_PARAMETERS: tuple[Option, ...] = ((TAKE_DIR,) + TAKE_OPTIONS +
                                           (FRAME_PREFIX, WORLD_FRAME) + EVALUATE_OPTIONS)
#: Every ROS parameter of the visual_hull node.
VISUAL_HULL_PARAMETERS: tuple[Option, ...] = (VOXEL_SIZE, HULL_VIEWS, HULL_QOS_DEPTH,
                                              BOX_SIZE, HULL_WAIT_FOR_SUBSCRIBERS,
                                              WAIT_FOR_SUBSCRIBERS_TIMEOUT)
OPTIONS: dict[str, Option] = {option.name: option for option in
                              PLAYBACK_PARAMETERS + (COMPRESSION, FRAME, IMAGES) +
                              EVALUATE_OPTIONS}


def _unset_to_none(value: Any) -> Any:
    return None if value == '' else value


def _check_sensor_names(names: tuple[str, ...]) -> None:
    bad = [name for name in names if not re.fullmatch(NAME_TOKEN, name)]
    if bad:
        raise SENSOR_NAMES.error(f'{describe_value(bad)} are not valid names (letters, digits '
                                 f'and single underscores, starting with a letter)')
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise SENSOR_NAMES.error(f'{describe_value(repeated)} given more than once: each '
                                 f'sensor needs a name of its own')


@dataclass(frozen=True)
class TakeOptions:
    """How to find and read a take (meanings in :data:`TAKE_OPTIONS`).

    The one set of take options shared by the Python API, the node and the commands.

    Values are validated on construction (:class:`OptionError` names the option);
    '' and empty lists mean "not given" and become None / ().
    """

    take: str | None = None
    orientations: str = ORIENTATIONS.default
    views: tuple[int, ...] = ()
    rle_order: str = RLE_ORDER.default
    rle_layout: str = RLE_LAYOUT.default
    length_unit: str = LENGTH_UNIT.default
    up_axis: str = UP_AXIS.default
    sensor_names: tuple[str, ...] = ()
    #: Frames per second; None = the files' samplingRate. Python API only.
    fps: float | None = None
    mesh_file: Path | None = None
    sensor_file: Path | None = None
    projection_dir: Path | None = None
    silhouette_files: tuple[Path, ...] = ()

    def __post_init__(self) -> None:
        for option in TAKE_OPTIONS:
            value = getattr(self, option.name)
            if option.kind == 'string' and isinstance(value, Path):
                value = str(value)
            if option.kind == 'string_array' and value is not None and not isinstance(
                    value, str):
                value = [str(v) if isinstance(v, Path) else v for v in value]
            if value is None:
                continue
            value = _unset_to_none(option.check(value))
            if option.name in ('mesh_file', 'sensor_file', 'projection_dir') and value:
                value = Path(value)
            if option.name == 'silhouette_files':
                value = tuple(Path(v) for v in value)
            if option.name == 'sensor_names':
                _check_sensor_names(value)
            object.__setattr__(self, option.name, value)
        if self.fps is not None:
            object.__setattr__(self, 'fps', FPS.check(self.fps))

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> TakeOptions:
        """From a name -> value mapping holding (at least) the take options' names."""
        names = {f.name for f in fields(cls)}
        return cls(**{name: value for name, value in values.items() if name in names})


def check_fields(instance: Any, options: Sequence[Option]) -> None:
    """Check each option's field of a frozen dataclass and store the checked (normalised) value.

    This is what every options object's ``__post_init__`` does.

    Raises:
        OptionError: a value the option does not allow (names it).
    """
    for option in options:
        object.__setattr__(instance, option.name, option.check(getattr(instance, option.name)))


@dataclass(frozen=True)
class StreamOptions:
    """How a take's topics are named and offered (meanings in :data:`STREAM_OPTIONS`)."""

    frame_prefix: str = FRAME_PREFIX.default
    world_frame: str = WORLD_FRAME.default
    imu_tf: bool = IMU_TF.default
    qos_depth: int = QOS_DEPTH.default

    def __post_init__(self) -> None:
        check_fields(self, STREAM_OPTIONS)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> StreamOptions:
        """From a name -> value mapping holding (at least) the stream options' names."""
        names = {f.name for f in fields(cls)}
        return cls(**{name: value for name, value in values.items() if name in names})


@dataclass(frozen=True)
class EvaluateOptions:
    """What a tracker is scored on, and how (meanings in :data:`EVALUATE_OPTIONS`)."""

    sensor_frames: tuple[str, ...] = ()
    pose_topics: tuple[str, ...] = ()
    reference_frame: str = REFERENCE_FRAME.default
    align: str = ALIGN.default
    failure_deg: float = FAILURE_DEG.default
    cloud_topic: str = CLOUD_TOPIC.default
    mesh_topic: str = MESH_TOPIC.default
    iou_step: int = IOU_STEP.default
    report: str = REPORT.default
    plot: str = PLOT.default

    def __post_init__(self) -> None:
        check_fields(self, EVALUATE_OPTIONS)
        if self.cloud_topic and self.mesh_topic:
            raise MESH_TOPIC.error('give the tracker\'s body as a cloud or as a mesh, not both '
                                   f'(cloud_topic is {self.cloud_topic!r})')

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> EvaluateOptions:
        """From a name -> value mapping holding (at least) the evaluate options' names."""
        names = {f.name for f in fields(cls)}
        return cls(**{name: value for name, value in values.items() if name in names})

    def frames_of_sensors(self, sensors: Sequence[str], prefix: str) -> tuple[str, ...]:
        """Per sensor, the name the tracker's value is found under ('' = not scored).

        That name is its pose topic, or its TF child frame (default
        ``<prefix>trk_<sensor>``).

        Raises:
            OptionError: ``sensor_frames`` or ``pose_topics`` not one per sensor.
        """
        for option, given in ((SENSOR_FRAMES, self.sensor_frames),
                              (POSE_TOPICS, self.pose_topics)):
            if given and len(given) != len(sensors):
                raise option.error(f'one entry per sensor: {len(sensors)} '
                                   f'({", ".join(sensors)}), got {len(given)}')
        if self.pose_topics:
            return self.pose_topics
        return self.sensor_frames or tuple(f'{prefix}trk_{sensor}' for sensor in sensors)
