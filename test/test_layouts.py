"""The ready-made layouts: config/mpi08.rviz, config/foxglove_layout.json, and the launch file.

Every topic and frame the layouts name must be one of the stream the launch file plays
(the demo take with config/playback.yaml), with the type and QoS the layout subscribes
with; the files must be installed where the docs and the launch file look for them.
"""

from __future__ import annotations

import ast
import json
import os
import re
import runpy
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from mpi08_ros import open_take
from mpi08_ros.messages import names
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import LATCHED, PER_FRAME, Topic
from mpi08_ros.nodes.playback.config import config_from_values
from mpi08_ros.options import PLAYBACK_PARAMETERS

REPO = Path(__file__).resolve().parents[1]
RVIZ = REPO / 'config' / 'mpi08.rviz'
LAYOUT = REPO / 'config' / 'foxglove_layout.json'
LAUNCH = REPO / 'launch' / 'playback.launch.py'
PARAMS = REPO / 'config' / 'playback.yaml'
PACKAGE = 'mpi08_ros'
#: The playback node's name (mpi08_ros.nodes.playback.node.NODE_NAME, which imports rclpy).
NODE_NAME = 'mpi08_playback'
PARAMETERS = {option.name: option for option in PLAYBACK_PARAMETERS}

# --- the stream the layouts are made for ------------------------------------------------------


@dataclass(frozen=True)
class Stream:
    """The default stream: topics by absolute name and every frame id it uses."""

    topics: dict[str, Topic]
    frames: frozenset[str]
    sensors: tuple[str, ...]
    views: tuple[int, ...]


def launch_parameters() -> dict[str, Any]:
    """config/playback.yaml's parameters of the playback node."""
    document = yaml.safe_load(PARAMS.read_text())
    assert list(document) == [NODE_NAME], 'the file must address the node by its name'
    return document[NODE_NAME]['ros__parameters']


@pytest.fixture(scope='module')
def stream(demo_dir) -> Stream:
    """The stream ``ros2 launch mpi08_ros playback.launch.py`` publishes: the built-in demo
    take (take_dir '') opened and named with config/playback.yaml."""
    config = config_from_values(launch_parameters())
    assert config.take_dir == '', 'the launch file plays the demo take'
    take = open_take(demo_dir, config.take)
    built = TakeStream(take, config.stream, publish_clock=config.publish_clock)
    frames = ({built.frames.world} | {built.frames.camera(view) for view in take.views}
              | {built.frames.imu(sensor) for sensor in take.sensors.names})
    return Stream({names.absolute(topic.name): topic for topic in built.topics},
                  frozenset(frames), tuple(take.sensors.names), tuple(take.views))


def test_the_stream_has_what_the_layouts_show(stream):
    # Not a tautology: a changed playback.yaml or naming rule must fail here first.
    assert stream.views == (0, 1, 2, 3)
    assert stream.sensors == ('left_shin', 'right_shin', 'upper_back', 'left_hand', 'right_hand')
    assert {'/tf', '/tf_static', '/mpi08/mesh', '/mpi08/skeleton', '/mpi08/cameras',
            '/mpi08/take_info'} <= set(stream.topics)
    assert 'mpi08_world' in stream.frames and 'mpi08_cam00_optical' in stream.frames
    assert 'mpi08_imu_left_shin' in stream.frames


def message_type(stream: Stream, topic: str) -> str:
    assert topic in stream.topics, f'{topic} is not a topic of the stream ({sorted(stream.topics)})'
    return stream.topics[topic].type_name


# --- RViz2 ----------------------------------------------------------------------------------

#: rviz_default_plugins display classes and the message type each subscribes to
#: (ros2/rviz rviz_default_plugins/plugins_description.xml, <message_type>), for the classes
#: a view of this stream may use; None: no topic of its own (Grid; TF reads /tf, /tf_static).
RVIZ_DISPLAYS: dict[str, str | None] = {
    'rviz_default_plugins/Grid': None,
    'rviz_default_plugins/TF': None,
    'rviz_default_plugins/Axes': None,
    'rviz_default_plugins/Marker': 'visualization_msgs/msg/Marker',
    'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
    'rviz_default_plugins/Pose': 'geometry_msgs/msg/PoseStamped',
    'rviz_default_plugins/Image': 'sensor_msgs/msg/Image',
    'rviz_default_plugins/Camera': 'sensor_msgs/msg/Image',
    'rviz_default_plugins/Imu': 'sensor_msgs/msg/Imu',
}
#: rviz_default_plugins tools, view controllers and transformation plugins (same file).
RVIZ_OTHER_CLASSES = {
    'rviz_default_plugins/Interact', 'rviz_default_plugins/MoveCamera',
    'rviz_default_plugins/Select', 'rviz_default_plugins/FocusCamera',
    'rviz_default_plugins/Measure', 'rviz_default_plugins/PublishPoint',
    'rviz_default_plugins/SetInitialPose', 'rviz_default_plugins/SetGoal',
    'rviz_default_plugins/Orbit', 'rviz_default_plugins/XYOrbit',
    'rviz_default_plugins/TopDownOrtho', 'rviz_default_plugins/TF',
}
#: rviz_common's panels and its display group.
RVIZ_COMMON = {'rviz_common/Displays', 'rviz_common/Selection', 'rviz_common/Tool Properties',
               'rviz_common/Views', 'rviz_common/Time', 'rviz_common/Group'}
#: The QoS strings of rviz_common's qos_profile_property.cpp.
DURABILITY = {LATCHED: 'Transient Local', PER_FRAME: 'Volatile'}


@pytest.fixture(scope='module')
def rviz() -> dict:
    document = yaml.safe_load(RVIZ.read_text())
    assert isinstance(document, dict)
    return document


def rviz_displays(displays: list[dict]) -> Iterator[dict]:
    """Every display, groups (rviz_common/Group) opened."""
    for display in displays:
        yield display
        if display['Class'] == 'rviz_common/Group':
            yield from rviz_displays(display['Displays'])


def test_rviz_config_has_rviz_structure(rviz):
    assert set(rviz) == {'Panels', 'Visualization Manager', 'Window Geometry'}
    manager = rviz['Visualization Manager']
    assert manager['Class'] == '' and manager['Name'] == 'root' and manager['Enabled'] is True
    for panel in rviz['Panels']:
        assert panel['Class'] in RVIZ_COMMON, panel
    for display in rviz_displays(manager['Displays']):
        assert display['Class'] in RVIZ_DISPLAYS or display['Class'] == 'rviz_common/Group', \
            display['Class']
        assert isinstance(display['Name'], str) and display['Enabled'] is True
    for tool in manager['Tools']:
        assert tool['Class'] in RVIZ_OTHER_CLASSES, tool
    assert manager['Views']['Current']['Class'] in RVIZ_OTHER_CLASSES
    assert manager['Transformation']['Current']['Class'] == 'rviz_default_plugins/TF'
    # rviz2 reads these two without a default (an unset bool otherwise).
    geometry = rviz['Window Geometry']
    assert geometry['Hide Left Dock'] is False and geometry['Hide Right Dock'] is False


def test_rviz_follows_the_world_frame_with_a_grid_in_the_xy_plane(rviz, stream):
    manager = rviz['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'mpi08_world'
    (grid,) = [d for d in rviz_displays(manager['Displays'])
               if d['Class'] == 'rviz_default_plugins/Grid']
    assert grid['Plane'] == 'XY'  # the world is z-up (up_axis: z_up)
    assert launch_parameters()['up_axis'] == 'z_up'
    (tf,) = [d for d in rviz_displays(manager['Displays'])
             if d['Class'] == 'rviz_default_plugins/TF']
    assert tf['Frames']['All Enabled'] is True
    assert {'/tf', '/tf_static'} <= set(stream.topics)  # what the TF display reads

    def frames(node: Any) -> Iterator[str]:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ('Fixed Frame', 'Reference Frame', 'Target Frame'):
                    yield value
                else:
                    yield from frames(value)
        elif isinstance(node, list):
            for item in node:
                yield from frames(item)

    named = set(frames(rviz))
    assert 'mpi08_world' in named
    for frame in named - {'<Fixed Frame>'}:
        assert frame in stream.frames, frame


def test_rviz_displays_subscribe_stream_topics_with_their_type_and_qos(rviz, stream):
    shown = {}
    for display in rviz_displays(rviz['Visualization Manager']['Displays']):
        expected_type = RVIZ_DISPLAYS.get(display['Class'])
        if expected_type is None:
            assert 'Topic' not in display, display['Name']
            continue
        topic = display['Topic']
        name = topic['Value']
        assert message_type(stream, name) == expected_type, (display['Name'], name)
        role = stream.topics[name].role
        assert topic['Durability Policy'] == DURABILITY[role], (name, role)
        # Our publishers are reliable: a reliable subscription matches and loses nothing
        # the publisher's history still holds.
        assert topic['Reliability Policy'] == 'Reliable', name
        assert topic['History Policy'] == 'Keep Last' and topic['Depth'] >= 1, name
        shown[name] = display['Class']
    assert shown == {
        '/mpi08/mesh': 'rviz_default_plugins/Marker',
        '/mpi08/skeleton': 'rviz_default_plugins/MarkerArray',
        '/mpi08/cameras': 'rviz_default_plugins/MarkerArray',
        **{f'/mpi08/cam{view:02d}/pose': 'rviz_default_plugins/Pose' for view in stream.views},
        '/mpi08/cam00/silhouette': 'rviz_default_plugins/Image',
    }


# --- Foxglove -------------------------------------------------------------------------------

#: Panel types of the layout (the part of a panel id before '!').
FOXGLOVE_PANELS = {'3D', 'Image', 'Plot'}
#: ROS schemas the 3D panel draws (ThreeDeeRender's scene extensions).
FOXGLOVE_3D_TYPES = {'visualization_msgs/msg/Marker', 'visualization_msgs/msg/MarkerArray',
                     'geometry_msgs/msg/PoseStamped', 'sensor_msgs/msg/CameraInfo',
                     'sensor_msgs/msg/Image'}


@pytest.fixture(scope='module')
def layout() -> dict:
    document = json.loads(LAYOUT.read_text())
    assert isinstance(document, dict)
    return document


def layout_leaves(node: Any) -> Iterator[str]:
    """The panel ids of a react-mosaic layout tree, checking each split on the way."""
    if isinstance(node, str):
        yield node
        return
    assert set(node) == {'first', 'second', 'direction', 'splitPercentage'}, node
    assert node['direction'] in ('row', 'column')
    assert 0 < node['splitPercentage'] < 100
    yield from layout_leaves(node['first'])
    yield from layout_leaves(node['second'])


def panels(layout: dict, kind: str) -> dict[str, dict]:
    return {key: value for key, value in layout['configById'].items()
            if key.split('!')[0] == kind}


def test_foxglove_layout_tree_and_panels_agree(layout):
    assert {'configById', 'layout', 'globalVariables', 'userNodes'} <= set(layout)
    leaves = list(layout_leaves(layout['layout']))
    assert len(leaves) == len(set(leaves)), 'a panel appears twice'
    assert set(leaves) == set(layout['configById'])
    for panel_id in leaves:
        assert re.fullmatch(r'([A-Za-z0-9]+)![A-Za-z0-9_]+', panel_id), panel_id
        assert panel_id.split('!')[0] in FOXGLOVE_PANELS, panel_id


def foxglove_topics(node: Any, where: str = '') -> Iterator[tuple[str, str]]:
    """(where, topic) of every topic-like string (keys and values starting with '/'),
    outside the 3D panel's "publish" settings (topics Foxglove publishes itself)."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == 'publish':
                continue
            if key.startswith('/'):
                yield where, key
            yield from foxglove_topics(value, f'{where}/{key}')
    elif isinstance(node, list):
        for item in node:
            yield from foxglove_topics(item, where)
    elif isinstance(node, str) and node.startswith('/'):
        yield where, node


def field_value(msg_class: type, path: str) -> Any:
    """The value at a message path (``orientation.w``) of a default message."""
    value = msg_class()
    for part in path.split('.'):
        assert part in type(value).get_fields_and_field_types(), (msg_class, path)
        value = getattr(value, part)
    return value


def test_every_foxglove_topic_is_a_stream_topic_of_the_right_type(layout, stream):
    found = list(foxglove_topics(layout['configById']))
    assert len(found) > 10
    for where, name in found:
        # A Plot path is <topic>.<field path>; our topic names contain no dots.
        topic, _, path = name.partition('.')
        message_type(stream, topic)
        if '/paths' in where:
            value = field_value(stream.topics[topic].msg_class, path)
            assert isinstance(value, float), (name, value)
    for panel_id, config in panels(layout, '3D').items():
        for topic, settings in config['topics'].items():
            assert message_type(stream, topic) in FOXGLOVE_3D_TYPES, (panel_id, topic)
            assert settings['visible'] is True  # 3D topics are off unless made visible


def test_foxglove_scene_follows_the_world_and_shows_mesh_skeleton_and_cameras(layout, stream):
    (scene,) = panels(layout, '3D').values()
    assert scene['followTf'] == 'mpi08_world' and scene['followMode'] == 'follow-pose'
    assert {'/mpi08/mesh', '/mpi08/skeleton', '/mpi08/cameras'} <= set(scene['topics'])
    for layer in scene['layers'].values():
        assert layer['frameId'] in stream.frames
        if layer['layerId'] == 'foxglove.Grid':
            assert layer['rotation'] == [0, 0, 0]  # the xy-plane of the z-up world
    for frame in scene['transforms']:
        assert frame.removeprefix('frame:') in stream.frames, frame


def test_foxglove_images_show_silhouettes_with_their_own_calibration(layout, stream):
    images = {config['imageMode']['imageTopic']: config['imageMode'].get('calibrationTopic')
              for config in panels(layout, 'Image').values()}
    assert {'/mpi08/cam00/silhouette', '/mpi08/cam01/silhouette'} <= set(images)
    for image, calibration in images.items():
        assert message_type(stream, image) == 'sensor_msgs/msg/Image'
        assert message_type(stream, calibration) == 'sensor_msgs/msg/CameraInfo'
        assert calibration.rsplit('/', 1)[0] == image.rsplit('/', 1)[0]  # the same camera


def test_foxglove_plots_the_imu_quaternions(layout, stream):
    plotted = set()
    for config in panels(layout, 'Plot').values():
        assert config['xAxisVal'] == 'timestamp'
        assert config['minYValue'] == -1 and config['maxYValue'] == 1  # unit quaternions
        for path in config['paths']:
            assert path['enabled'] is True and path['timestampMethod'] == 'receiveTime'
            match = re.fullmatch(r'/mpi08/imu/(\w+)\.orientation\.([wxyz])', path['value'])
            assert match, path['value']
            assert message_type(stream, f'/mpi08/imu/{match[1]}') == 'sensor_msgs/msg/Imu'
            plotted.add((match[1], match[2]))
    # One whole quaternion, and w (the rotation's half angle) of every sensor.
    assert {('left_shin', c) for c in 'wxyz'} <= plotted
    assert {(sensor, 'w') for sensor in stream.sensors} <= plotted


# --- the parameters file --------------------------------------------------------------------


def test_playback_yaml_sets_only_declared_parameters_to_allowed_values():
    parameters = launch_parameters()
    for name, value in parameters.items():
        assert name in PARAMETERS, f'{name} is not a parameter of the playback node'
        PARAMETERS[name].check(value)  # raises OptionError naming the parameter
    config_from_values(parameters)
    assert parameters['world_frame'] == 'mpi08_world'


def test_the_node_name_is_the_one_the_files_address():
    from mpi08_ros.nodes.playback.node import NODE_NAME as node_name

    assert node_name == NODE_NAME


# --- the launch file ------------------------------------------------------------------------

#: Stands for the package's share directory in launch paths.
SHARE = '<share:mpi08_ros>'


@dataclass
class LaunchNode:
    """A Node action, its substitutions performed."""

    package: str
    executable: str
    name: str | None
    parameters: list[str | dict[str, Any]]  # files (under SHARE) and dicts, in order
    arguments: list[str]
    enabled: bool  # its condition (True when it has none)


@dataclass
class LaunchSummary:
    defaults: dict[str, str] = field(default_factory=dict)  # launch argument -> its default
    nodes: list[LaunchNode] = field(default_factory=list)

    def node(self, package: str, executable: str) -> LaunchNode:
        (found,) = [n for n in self.nodes if (n.package, n.executable) == (package, executable)]
        return found


def ros_launch_available() -> bool:
    """True where ROS 2's launch imports. With the repository root on sys.path, our own
    launch/ directory imports as an (empty) namespace package: that is not ROS launch."""
    try:
        import launch
    except ImportError:
        return False
    return hasattr(launch, 'LaunchDescription')


def summary_from_launch(path: Path, overrides: dict[str, str], share: Path) -> LaunchSummary:
    """Load the launch file with ROS launch, as IncludeLaunchDescription does, and perform
    the substitutions of its arguments and nodes (FindPackageShare finds ``share``)."""
    # launch.launch_context, not `from launch`: type checkers take our launch/ for it.
    from launch.actions import DeclareLaunchArgument
    from launch.launch_context import LaunchContext
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from launch.substitutions import LocalSubstitution
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions
    from launch_ros.actions import Node
    from launch_ros.utilities import evaluate_parameters

    context = LaunchContext()
    context.launch_configurations.update(overrides)
    description = PythonLaunchDescriptionSource(str(path)).get_launch_description(context)
    summary = LaunchSummary()

    def text(value: Any) -> str:
        return perform_substitutions(context, normalize_to_list_of_substitutions(value))

    def shared(value: str) -> str:
        """A path under the share directory as the syntax-tree summary writes it."""
        if not Path(value).is_relative_to(share):
            return value
        return f'{SHARE}/{Path(value).relative_to(share).as_posix()}'

    for entity in description.entities:
        if isinstance(entity, DeclareLaunchArgument):
            summary.defaults[entity.name] = shared(
                perform_substitutions(context, entity.default_value))
            entity.execute(context)  # sets the configuration unless overridden
        elif isinstance(entity, Node):
            # Node keeps its normalised parameters private; launch_ros evaluates them so.
            parameters: list[str | dict[str, Any]] = [
                dict(item) if isinstance(item, dict) else shared(str(item))
                for item in evaluate_parameters(context, entity._Node__parameters)]
            arguments = []
            for part in entity.cmd[1:]:  # [0] finds the executable (rviz2 may be absent)
                if any(isinstance(s, LocalSubstitution) for s in part):
                    break
                value = perform_substitutions(context, part)
                if value == '--ros-args':
                    break
                arguments.append(shared(value))
            name = entity._Node__node_name
            summary.nodes.append(LaunchNode(
                package=text(entity.node_package), executable=text(entity.node_executable),
                name=None if name is None else text(name), parameters=parameters,
                arguments=arguments,
                enabled=entity.condition is None or entity.condition.evaluate(context)))
        else:
            raise AssertionError(f'unexpected launch entity {entity!r}')
    return summary


def summary_from_ast(path: Path, overrides: dict[str, str]) -> LaunchSummary:
    """The same summary from the launch file's syntax tree, where ROS launch is missing:
    ``generate_launch_description`` may bind names and must return
    ``LaunchDescription([...])`` of DeclareLaunchArgument and Node calls, whose arguments
    are literals, FindPackageShare, PathJoinSubstitution, LaunchConfiguration and
    IfCondition. Anything else fails the test (so it cannot pass by ignoring code)."""
    tree = ast.parse(path.read_text(), str(path))
    (function,) = [node for node in tree.body if isinstance(node, ast.FunctionDef)
                   and node.name == 'generate_launch_description']
    bound: dict[str, ast.expr] = {}
    returned = None
    for statement in function.body:
        if isinstance(statement, ast.Assign) and len(statement.targets) == 1 \
                and isinstance(statement.targets[0], ast.Name):
            bound[statement.targets[0].id] = statement.value
        elif isinstance(statement, ast.Return):
            returned = statement.value
        else:
            raise AssertionError(f'line {statement.lineno}: unexpected {ast.dump(statement)}')
    configurations = dict(overrides)

    def call_name(node: ast.Call) -> str:
        assert isinstance(node.func, ast.Name), ast.dump(node)
        return node.func.id

    def value(node: ast.expr) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, (ast.List, ast.Tuple)):
            return [value(item) for item in node.elts]
        if isinstance(node, ast.Dict):
            # launch_ros reads a substituted value as YAML ('true' -> True).
            return {value(k): value(v) if isinstance(v, ast.Constant) else yaml.safe_load(value(v))
                    for k, v in zip(node.keys, node.values) if k is not None}
        if isinstance(node, ast.Name):
            assert node.id in bound, f'line {node.lineno}: unknown name {node.id}'
            return value(bound[node.id])
        assert isinstance(node, ast.Call), f'line {node.lineno}: unexpected {ast.dump(node)}'
        kind, args = call_name(node), [value(arg) for arg in node.args]
        assert not node.keywords, f'line {node.lineno}: unexpected keywords of {kind}'
        if kind == 'FindPackageShare':
            return f'<share:{args[0]}>'
        if kind == 'PathJoinSubstitution':
            return '/'.join(args[0])
        if kind == 'LaunchConfiguration':
            assert args[0] in configurations, f'line {node.lineno}: {args[0]} used before declared'
            return configurations[args[0]]
        if kind == 'IfCondition':
            # launch's evaluate_condition_expression
            assert args[0].lower() in ('true', 'false', '1', '0'), args[0]
            return args[0].lower() in ('true', '1')
        raise AssertionError(f'line {node.lineno}: unexpected call {kind}')

    assert isinstance(returned, ast.Call) and call_name(returned) == 'LaunchDescription'
    (entities,) = returned.args
    assert isinstance(entities, ast.List)
    summary = LaunchSummary()
    for entity in entities.elts:
        assert isinstance(entity, ast.Call), ast.dump(entity)
        kind = call_name(entity)
        kwargs = {k.arg: k.value for k in entity.keywords}
        if kind == 'DeclareLaunchArgument':
            name = value(entity.args[0])
            summary.defaults[name] = value(kwargs['default_value'])
            configurations.setdefault(name, summary.defaults[name])
        elif kind == 'Node':
            known = {'package', 'executable', 'name', 'parameters', 'arguments', 'condition',
                     'output', 'emulate_tty'}
            assert set(kwargs) <= known, set(kwargs) - known
            summary.nodes.append(LaunchNode(
                package=value(kwargs['package']), executable=value(kwargs['executable']),
                name=value(kwargs['name']) if 'name' in kwargs else None,
                parameters=value(kwargs['parameters']) if 'parameters' in kwargs else [],
                arguments=value(kwargs['arguments']) if 'arguments' in kwargs else [],
                enabled=value(kwargs['condition']) if 'condition' in kwargs else True))
        else:
            raise AssertionError(f'line {entity.lineno}: unexpected launch entity {kind}')
    return summary


@pytest.fixture
def load_launch(tmp_path, monkeypatch):
    """summarise(overrides) with ROS launch where it imports, else from the syntax tree."""
    if not ros_launch_available():
        return lambda overrides: summary_from_ast(LAUNCH, overrides)
    # An install prefix of this checkout, first in the ament index, for FindPackageShare.
    prefix = tmp_path / 'prefix'
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / PACKAGE).write_text('')
    share = prefix / 'share' / PACKAGE
    for directory in ('config', 'launch'):
        shutil.copytree(REPO / directory, share / directory)
    monkeypatch.setenv('AMENT_PREFIX_PATH',
                       os.pathsep.join([str(prefix), os.environ.get('AMENT_PREFIX_PATH', '')]))
    return lambda overrides: summary_from_launch(share / 'launch' / LAUNCH.name, overrides, share)


LOADER = 'ros-launch' if ros_launch_available() else 'syntax-tree'


@pytest.mark.parametrize('loader', [LOADER])
def test_launch_file_plays_the_params_file_and_rviz_only_on_request(loader, load_launch):
    for overrides, rviz_on, loop in (({}, False, False), ({'rviz': 'true'}, True, True),
                                     ({'rviz': 'true', 'loop': 'false'}, True, False)):
        summary = load_launch(overrides)
        assert summary.defaults['rviz'] == 'false'
        assert summary.defaults['params_file'] == f'{SHARE}/config/playback.yaml'
        playback = summary.node(PACKAGE, 'playback')
        assert playback.name == NODE_NAME and playback.enabled
        params_file, own = playback.parameters
        assert params_file == f'{SHARE}/config/playback.yaml'
        assert own == {'loop': loop}, overrides
        for name, value in own.items():
            PARAMETERS[name].check(value)
        viewer = summary.node('rviz2', 'rviz2')
        assert viewer.enabled is rviz_on, overrides
        assert viewer.arguments == ['-d', f'{SHARE}/config/mpi08.rviz']
        assert viewer.parameters == [{'use_sim_time': False}]
        assert len(summary.nodes) == 2
        # RViz2 comes first: where rviz2 is missing, launch fails on it before the
        # playback node exists, so no playback process outlives ros2 launch.
        assert [node.package for node in summary.nodes] == ['rviz2', PACKAGE]


def installed_data_files(monkeypatch) -> dict[str, set[str]]:
    """setup.py's data_files (install directory -> source files), setup() not run."""
    captured: dict[str, Any] = {}
    import setuptools

    monkeypatch.setattr(setuptools, 'setup', lambda **kwargs: captured.update(kwargs))
    monkeypatch.chdir(REPO)  # its globs are relative, as colcon and pip run it
    runpy.run_path(str(REPO / 'setup.py'))
    return {directory: set(files) for directory, files in captured['data_files']}


def test_layouts_and_launch_file_are_installed_to_the_share_directory(monkeypatch):
    data_files = installed_data_files(monkeypatch)
    assert {'config/playback.yaml', 'config/mpi08.rviz',
            'config/foxglove_layout.json'} <= data_files[f'share/{PACKAGE}/config']
    assert 'launch/playback.launch.py' in data_files[f'share/{PACKAGE}/launch']
    for files in data_files.values():
        for file in files:
            assert (REPO / file).is_file(), file
