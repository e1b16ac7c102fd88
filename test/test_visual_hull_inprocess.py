"""The visual_hull node in-process, fed frame by frame by a test publisher of the
stream's own serialised messages: view selection, the carve against the geometry
package's, bad and incomplete frames, and bad parameters."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2

from mpi08_ros import open_take
from mpi08_ros.errors import OptionError
from mpi08_ros.geometry import camera, carve
from mpi08_ros.messages import cdr, names
from mpi08_ros.messages.build import camera_info_message, camera_pose_message
from mpi08_ros.messages.read import cloud_points, world_to_camera
from mpi08_ros.messages.stamps import time_msg
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.nodes.visual_hull.node import VisualHullNode
from mpi08_ros.ros.qos import qos_profile

from domains import next_domain_id
from ros_helpers import Graph, Listener, nodes_started_in, stamp_ns

pytestmark = [pytest.mark.ros]
CLOUD = '/mpi08/visual_hull'


@pytest.fixture(scope='module')
def take(small_dir):
    return open_take(small_dir)  # 4 views of 160 x 120, 24 frames


@pytest.fixture
def graph():
    graph = Graph(next_domain_id())
    yield graph
    graph.close()


class Feeder:
    """Publishes a take's stream as playback does (the same bytes), one frame at a
    time: latched messages at once, ``frame(k)`` on demand."""

    def __init__(self, graph: Graph, take) -> None:
        self.stream = TakeStream(take)
        self.node = graph.add(Node('feeder', context=graph.context))
        self.publishers = {topic.name: self.node.create_publisher(
            topic.msg_class, topic.name, qos_profile(topic.role, 100))
            for topic in self.stream.topics if topic.msg_class is not None}
        for index, data in self.stream.static_messages():
            self.publish(index, data)

    def publish(self, index: int, data: bytes) -> None:
        publisher = self.publishers.get(self.stream.topics[index].name)
        if publisher is not None:
            publisher.publish(data)

    def frame(self, k: int, replace=None, skip=()) -> int:
        """Publish frame ``k`` (``replace``: topic name -> bytes; ``skip``: topic names
        not published); its stamp."""
        for index, data in self.stream.frame_messages(k):
            name = self.stream.topics[index].name
            if name not in skip:
                self.publish(index, (replace or {}).get(name, data))
        return self.stream.stamp_ns(k)

    def subscriptions(self, topic: str) -> int:
        return self.publishers[topic].get_subscription_count()


@pytest.fixture
def hull(graph):
    """Start a VisualHullNode in the graph with parameter overrides."""
    yield from nodes_started_in(graph, lambda overrides: VisualHullNode(
        context=graph.context, parameter_overrides=overrides))


def running(node: VisualHullNode, feeder: Feeder, views, listener: Listener) -> None:
    """Wait until the node subscribed to every view's camera topics (as the feeder's
    publishers see it) and the listener is matched on the cloud."""
    def ready(_):
        return node.state == 'running' and all(
            feeder.subscriptions(topic(view)) == 1 for view in views
            for topic in (names.camera_info_topic, names.silhouette_topic))
    assert listener.wait_for(ready, 30), node.state
    assert listener.wait_for(lambda _: node.publisher.get_subscription_count() >= 1, 30)


def expected_hull(take, node: VisualHullNode, views, frame: int) -> np.ndarray:
    """The geometry package's carve of the frame, on the node's grid, from the cameras
    as a subscriber reconstructs them (K from camera_info, M from the pose)."""
    cameras = []
    for view in views:
        pose = camera_pose_message(take.cameras[view], take.world, time_msg(0), 'w').pose
        cameras.append(camera(take.cameras[view].K, world_to_camera(pose),
                              take.image_size(view)))
    masks = [take.mask(view, frame) for view in views]
    return carve(masks, cameras, node.grid).centres.astype(np.float32)


def test_the_chosen_views_are_carved_exactly_as_the_geometry_package_does(graph, hull, take):
    feeder = Feeder(graph, take)
    listener = Listener(graph, [(CLOUD, PointCloud2, 'frame')])
    node = hull(views=[0, 2], box_size=2.5, voxel_size=0.04)
    running(node, feeder, (0, 2), listener)
    assert node.views == (0, 2) and node.world_frame == 'mpi08_world'
    assert feeder.subscriptions('mpi08/cam01/silhouette') == 0  # not chosen
    assert node.grid.side * node.grid.voxel_size == pytest.approx(2.56)  # 2.5 m, whole voxels
    stamps = []
    for count, k in enumerate((0, 5), 1):  # one frame at a time: none is skipped
        stamps.append(feeder.frame(k))
        assert listener.wait_for(lambda r, count=count: len(r[CLOUD]) >= count, 30), \
            node.summary()
    clouds = listener.messages(CLOUD)
    assert [stamp_ns(c) for c in clouds] == stamps
    for cloud, k in zip(clouds, (0, 5)):
        np.testing.assert_array_equal(cloud_points(cloud), expected_hull(take, node, (0, 2), k))
    assert node.close() == 0
    assert node.summary().startswith('carved 2 of 2 complete frames (skipped 0, rejected 0; '
                                     '0 incomplete, 0 late messages)')


def test_bad_and_incomplete_frames_are_counted_and_the_stream_goes_on(graph, hull, take):
    feeder = Feeder(graph, take)
    listener = Listener(graph, [(CLOUD, PointCloud2, 'frame')])
    node = hull(voxel_size=0.04)  # views found in the graph
    running(node, feeder, take.views, listener)
    assert node.views == tuple(take.views)
    # Frame 1: cam03's camera_info says another image size (the silhouette disagrees).
    info = camera_info_message(take.cameras[3], 80, 60, time_msg(feeder.stream.stamp_ns(1)),
                               'mpi08_cam03_optical')
    feeder.frame(1, replace={'mpi08/cam03/camera_info': cdr.serialize(info)})
    assert listener.wait_for(lambda _: node.stats.rejected == 1, 30), node.summary()
    # Frame 2: cam01's silhouette never comes.
    feeder.frame(2, skip={'mpi08/cam01/silhouette'})
    last = feeder.frame(3)
    assert listener.wait_for(lambda r: len(r[CLOUD]) >= 1, 30), node.summary()
    assert [stamp_ns(c) for c in listener.messages(CLOUD)] == [last]
    assert node.close() == 0
    assert node.summary().startswith('carved 1 of 2 complete frames (skipped 0, rejected 1; '
                                     '1 incomplete, 0 late messages)'), node.summary()


def test_a_grid_too_fine_for_the_box_fails_the_node_naming_voxel_size(graph, hull, take):
    Feeder(graph, take)
    node = hull(voxel_size=0.001)  # a 3.7 m cube at 1 mm: 5e10 voxels
    assert node.done.wait(30)
    assert node.exit_code == 1 and node.close() == 1 and node.state == 'calibrating'


def test_bad_parameters_are_refused_at_construction(graph):
    for name, value, match in (('views', [1, 1], 'views: .* more than once'),
                               ('voxel_size', 0.0001, 'voxel_size'),
                               ('box_size', -1.0, 'box_size')):
        with pytest.raises(OptionError, match=match):
            VisualHullNode(context=graph.context,
                           parameter_overrides=[Parameter(name, value=value)])
