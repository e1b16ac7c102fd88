"""The node's pure parts: parameter validation, the scheduler's clock, DDS set-up."""

from __future__ import annotations

import pytest

from mpi08_ros.cli.playback import configure_fastdds
from mpi08_ros.playback.config import PARAMETERS, ConfigError, PlaybackConfig, config_from_values
from mpi08_ros.playback.scheduler import Scheduler


def test_defaults_match_the_declared_parameters():
    config = PlaybackConfig()
    for spec in PARAMETERS:
        value = getattr(config, spec.name)
        assert value == (tuple(spec.default) if isinstance(spec.default, list) else spec.default)


@pytest.mark.parametrize('values, name', [
    ({'rate': -1.0}, 'rate'), ({'rate': 0.0}, 'rate'), ({'orientations': 'raw'}, 'orientations'),
    ({'start_frame': 5, 'end_frame': 2}, 'end_frame'), ({'qos_depth': 0}, 'qos_depth'),
    ({'views': [1, -2]}, 'views'), ({'up_axis': 'x'}, 'up_axis'), ({'loop': 'yes'}, 'loop'),
])
def test_bad_values_name_the_parameter(values, name):
    with pytest.raises(ConfigError, match=f'^parameter {name}: '):
        config_from_values(values)


def test_good_values():
    config = config_from_values({'rate': 2, 'views': [3, 1], 'end_frame': -1})
    assert config.rate == 2.0 and config.views == (3, 1)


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
