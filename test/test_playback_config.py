"""The node's pure parts: parameter validation, the scheduler's clock, DDS set-up."""

from __future__ import annotations

from dataclasses import fields

import pytest

from mpi08_ros.errors import OptionError
from mpi08_ros.nodes.playback.config import PlaybackConfig, config_from_values, config_values
from mpi08_ros.nodes.playback.scheduler import Scheduler, play_order
from mpi08_ros.options import PLAYBACK_OPTIONS, PLAYBACK_PARAMETERS, StreamOptions, TakeOptions
from mpi08_ros.ros.fastdds import configure_fastdds


def test_config_fields_are_the_declared_parameters_with_their_defaults():
    config = PlaybackConfig()
    own = [f.name for f in fields(PlaybackConfig) if f.name not in ('take', 'stream')]
    assert own == ['take_dir'] + [option.name for option in PLAYBACK_OPTIONS]
    values = config_values(config)
    assert list(values) == [option.name for option in PLAYBACK_PARAMETERS]
    for option in PLAYBACK_PARAMETERS:
        assert values[option.name] == option.default, option.name
    assert config_from_values(values) == config


def test_config_round_trips_through_parameter_values():
    config = config_from_values({'views': [3, 1], 'rate': 2, 'mesh_file': '/x/MeshModel.dat',
                                 'world_frame': 'map', 'loop': True})
    assert config.take == TakeOptions(views=(3, 1), mesh_file='/x/MeshModel.dat')
    assert config.stream == StreamOptions(world_frame='map')
    assert config.rate == 2.0 and config.loop
    assert config_from_values(config_values(config)) == config


@pytest.mark.parametrize('values, name', [
    ({'rate': -1.0}, 'rate'), ({'rate': 0.0005}, 'rate'), ({'orientations': 'raw'},
                                                           'orientations'),
    ({'start_frame': 5, 'end_frame': 2}, 'end_frame'), ({'qos_depth': 0}, 'qos_depth'),
    ({'views': [1, -2]}, 'views'), ({'up_axis': 'x'}, 'up_axis'), ({'loop': 'yes'}, 'loop'),
    ({'up_axis': True}, 'up_axis'), ({'world_frame': 'a b'}, 'world_frame'),
])
def test_bad_values_name_the_parameter(values, name):
    with pytest.raises(OptionError) as caught:
        config_from_values(values)
    assert caught.value.name == name


def test_messages_say_what_is_allowed():
    with pytest.raises(OptionError, match=r'must be >= 0.001, got 0.0005'):
        config_from_values({'rate': 0.0005})
    with pytest.raises(OptionError, match=r'expected one of .*got true \(YAML read the value '
                       r'as a bool'):
        config_from_values({'up_axis': True})


def test_play_order_loops_and_counts():
    items = [(i.count, i.index, i.loop_pass) for _, i in zip(range(5), play_order(3, 4, True))]
    assert items == [(0, 3, 0), (1, 4, 0), (2, 3, 1), (3, 4, 1), (4, 3, 2)]
    assert [i.index for i in play_order(3, 5, False)] == [3, 4, 5]


def test_scheduler_deadlines_pause_resume_step_and_rate():
    s = Scheduler(start=10, end=13, fps=40.0, rate=1.0, loop=False, paused=False, now=100.0)
    assert s.due() == 100.0 and s.next_index == 10
    s.frame_done()
    assert s.due() == pytest.approx(100.025)
    s.pause(100.010)  # 10 ms into the 25 ms gap
    assert s.due() is None
    s.resume(200.0)  # the remaining 15 ms of the gap, after the pause
    assert s.due() == pytest.approx(200.015)
    s.set_rate(2.0, 200.0)
    assert s.due() == pytest.approx(200.0075)
    s.pause(200.0)
    assert s.step(200.0) and s.next_index == 11
    s.frame_done()
    assert s.paused and s.due() is None
    s.resume(300.0)
    assert s.due() == pytest.approx(300.0125)  # one frame period at rate 2
    s.frame_done()
    s.frame_done()
    assert s.finished and s.due() is None


def test_scheduler_loops_and_restarts_its_clock():
    s = Scheduler(start=0, end=1, fps=40.0, rate=4.0, loop=True, paused=False, now=0.0)
    for expected in (0, 1, 0, 1):
        assert s.next_index == expected
        s.frame_done()
    assert s.loop_pass == 2 and not s.finished
    s.restart_clock(50.0)
    assert s.due() == 50.0


def test_fastdds_profile_only_when_the_user_has_not_configured_dds():
    environ: dict = {}
    profile = configure_fastdds(environ)
    assert profile and profile.endswith('fastdds_large_data.xml')
    assert environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == profile
    for user_setting in ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                         {'FASTDDS_BUILTIN_TRANSPORTS': 'LARGE_DATA'},
                         {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
                         {'MPI08_ROS_FASTDDS_PROFILE': '0'}):
        environ = dict(user_setting)
        assert configure_fastdds(environ) is None
        assert environ == user_setting
