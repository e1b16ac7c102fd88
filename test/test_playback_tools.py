"""The node as ROS tools see it, in its own process: ``ros2 param dump`` and its round trip,
integers for doubles, misspelt parameters, and the keys on a terminal (a pseudo-terminal
that is the node's controlling terminal, as a shell's is)."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import resource
import signal
import subprocess
import termios
import threading
import time
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from mpi08_ros.demo.synthetic import small_options, write_demo_take
from mpi08_ros.options import PLAYBACK_PARAMETERS

from ros_helpers import MPI08, NODE, Listener, NodeProcess

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: rcl_interfaces/msg/ParameterType -> the ParameterValue field holding the value.
FIELDS = {ParameterType.PARAMETER_BOOL: 'bool_value',
          ParameterType.PARAMETER_INTEGER: 'integer_value',
          ParameterType.PARAMETER_DOUBLE: 'double_value',
          ParameterType.PARAMETER_STRING: 'string_value',
          ParameterType.PARAMETER_INTEGER_ARRAY: 'integer_array_value',
          ParameterType.PARAMETER_DOUBLE_ARRAY: 'double_array_value',
          ParameterType.PARAMETER_STRING_ARRAY: 'string_array_value',
          ParameterType.PARAMETER_BOOL_ARRAY: 'bool_array_value',
          ParameterType.PARAMETER_BYTE_ARRAY: 'byte_array_value'}


class StatusReader:
    """``~/status`` of the node, every message parsed, with a wait for one."""

    def __init__(self, listener: Listener) -> None:
        self.messages: list[dict] = []
        self._changed = threading.Condition()
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        listener.node.create_subscription(String, f'{NODE}/status', self._store, qos)

    def _store(self, msg: String) -> None:
        with self._changed:
            self.messages.append(json.loads(msg.data))
            self._changed.notify_all()

    def wait_for(self, predicate, timeout: float = 60.0) -> dict:
        with self._changed:
            start = len(self.messages) - 1 if self.messages else 0
            assert self._changed.wait_for(
                lambda: any(predicate(m) for m in self.messages[start:]), timeout), \
                self.messages[-3:]
            return next(m for m in self.messages[start:] if predicate(m))


def parameter_dump(listener: Listener, node: str = NODE) -> dict:
    """What ``ros2 param dump`` does: list_parameters, then get_parameters of every name in
    one request (rclpy answers it with nothing if one of them is unset)."""
    names = listener.call(f'{node}/list_parameters', service_type=ListParameters,
                          request=ListParameters.Request()).result.names
    values = listener.call(f'{node}/get_parameters', service_type=GetParameters,
                           request=GetParameters.Request(names=list(names))).values
    assert len(values) == len(names), 'get_parameters answered with nothing: one is unset'
    dumped = {}
    for name, value in zip(names, values):
        assert value.type != ParameterType.PARAMETER_NOT_SET, name
        raw = getattr(value, FIELDS[value.type])
        dumped[name] = list(raw) if not isinstance(raw, (bool, int, float, str)) else raw
    return dumped


def set_parameter(listener: Listener, name: str, value: ParameterValue):
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=value)])
    return listener.call(f'{NODE}/set_parameters', service_type=SetParameters,
                         request=request).results[0]


def test_param_dump_has_every_parameter_and_its_yaml_starts_the_same_stream(
        ros_env, tmp_path, take_dir):
    listener = Listener(ros_env, [])
    node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, start_paused=True,
                       views=[1, 2])
    second = None
    try:
        dumped = parameter_dump(listener)
        assert {o.name for o in PLAYBACK_PARAMETERS} <= set(dumped)
        assert dumped['views'] == [1, 2] and dumped['sensor_names'] == []
        assert dumped['silhouette_files'] == [] and dumped['topics'] == []
        assert dumped['rate'] == 1.0
        params = tmp_path / 'dumped.yaml'
        params.write_text(yaml.safe_dump({'mpi08_playback': {'ros__parameters': dumped}}))
        node.signal(signal.SIGINT)
        assert node.wait(60) == 0, node.log
        second = NodeProcess(ros_env, tmp_path, params_file=params)
        assert parameter_dump(listener) == dumped
        info = listener_take_info(listener)
        assert info['views'][0]['view'] == 1 and len(info['views']) == 2
        assert 'is not a parameter' not in second.log
    finally:
        node.close()
        if second is not None:
            second.signal(signal.SIGINT)
            second.wait(60)
            second.close()
        listener.close()


def listener_take_info(listener: Listener) -> dict:
    got: list[dict] = []
    done = threading.Event()

    def store(msg: String) -> None:
        got.append(json.loads(msg.data))
        done.set()
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    listener.node.create_subscription(String, '/mpi08/take_info', store, qos)
    assert done.wait(60)
    return got[0]


def test_an_integer_for_a_double_is_that_double_and_a_typo_is_named(ros_env, tmp_path,
                                                                       take_dir):
    listener = Listener(ros_env, [])
    node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, start_paused=True, rate=2,
                       rat=3.0)
    try:
        assert parameter_dump(listener)['rate'] == 2.0  # -p rate:=2
        result = set_parameter(listener, 'rate', ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=3))  # ros2 param set ... 3
        assert result.successful, result.reason
        assert parameter_dump(listener)['rate'] == 3.0
        refused = set_parameter(listener, 'rate', ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0))
        assert not refused.successful and '0.001' in refused.reason
        deadline = time.monotonic() + 60
        while "'rat' is not a parameter" not in node.log:
            assert time.monotonic() < deadline, node.log
            time.sleep(0.05)
        assert node.log.count("'rat' is not a parameter of mpi08_playback, ignored; did you "
                              "mean rate?") == 1
    finally:
        node.signal(signal.SIGINT)
        node.wait(60)
        node.close()
        listener.close()


def test_a_double_for_an_integer_is_refused_in_our_words(ros_env, tmp_path, take_dir):
    node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, start_frame=2.5)
    try:
        assert node.wait(60) == 1
        assert 'parameter start_frame: expected an integer, got 2.5' in node.log
        assert 'Traceback' not in node.log
    finally:
        node.close()


# --- the keys ---------------------------------------------------------------------------------

class Terminal:
    """The node with a pseudo-terminal as its controlling terminal and stdin (and stderr),
    as a shell starts it; stdout goes to a file."""

    def __init__(self, env: dict, tmp_path: Path, *args: str, limit_file_size: int = 0) -> None:
        self.leader, self.follower = pty.openpty()
        self.original = termios.tcgetattr(self.follower)
        self.out = open(tmp_path / 'terminal_node.out', 'w')

        def become_the_terminal_s_process() -> None:  # after the new session began
            fcntl.ioctl(0, termios.TIOCSCTTY, 0)
            if limit_file_size:
                resource.setrlimit(resource.RLIMIT_FSIZE, (limit_file_size, limit_file_size))
        self.process = subprocess.Popen(
            [MPI08, 'playback', '--ros-args', *args], stdin=self.follower, stdout=self.out,
            stderr=self.follower, env=env, start_new_session=True,
            preexec_fn=become_the_terminal_s_process)
        self.shown = b''
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.leader, 4096)
            except OSError:
                return
            if not data:
                return
            self.shown += data

    def press(self, keys: bytes) -> None:
        os.write(self.leader, keys)

    def wait(self, timeout: float = 60.0) -> int:
        return self.process.wait(timeout)

    def mode(self) -> list:
        return termios.tcgetattr(self.follower)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)
        self.out.close()
        for fd in (self.follower, self.leader):
            try:
                os.close(fd)
            except OSError:
                pass


def test_every_key_on_the_terminal_and_the_terminal_restored_after_ctrl_c(ros_env, tmp_path,
                                                                          take_dir):
    listener = Listener(ros_env, [])
    status = StatusReader(listener)
    terminal = Terminal(ros_env, tmp_path, '-p', f'take_dir:={take_dir}', '-p',
                        'start_paused:=true', '-p', 'loop:=true', '-p', 'start_frame:=3')
    try:
        status.wait_for(lambda s: s['paused'] and s['next_frame'] == 3)
        assert terminal.mode() != terminal.original  # cbreak: keys one by one
        terminal.press(b'\x1b[C')  # RIGHT: the next frame
        status.wait_for(lambda s: s['frame'] == 3)
        terminal.press(b'\x1b[C')
        status.wait_for(lambda s: s['frame'] == 4)
        terminal.press(b'\x1b[D')  # LEFT: the frame before
        assert status.wait_for(lambda s: s['frame'] == 3)['paused']
        terminal.press(b'\x1b[A')  # UP: rate x 1.1, and the parameter follows
        status.wait_for(lambda s: s['rate'] == pytest.approx(1.1))
        assert parameter_dump(listener)['rate'] == pytest.approx(1.1)
        terminal.press(b'\x1b[B')  # DOWN: / 1.1
        status.wait_for(lambda s: s['rate'] == pytest.approx(1.0))
        terminal.press(b' ')  # SPACE: play ...
        status.wait_for(lambda s: not s['paused'] and s['state'] == 'playing')
        terminal.press(b' ')  # ... and pause again
        status.wait_for(lambda s: s['paused'])
        terminal.press(b'\x1b[H')  # HOME: back to start_frame
        status.wait_for(lambda s: s['paused'] and s['next_frame'] == 3)
        terminal.press(b'\x03')  # Ctrl-C: SIGINT to the foreground process group
        assert terminal.wait() == 0
        assert terminal.mode() == terminal.original
        shown = terminal.shown.decode(errors='replace')
        assert shown.count('keys: SPACE pause/resume') == 1  # the key map, once
        assert '\rframe ' in shown and ' rate 1 ' in shown  # the status line on a terminal
        assert 'Traceback' not in shown
    finally:
        terminal.close()
        listener.close()


@pytest.fixture(scope='module')
def long_take(tmp_path_factory):
    return write_demo_take(tmp_path_factory.mktemp('long'), small_options(
        frames=120, width=320, height=240))


def test_the_terminal_is_restored_after_sigterm_and_after_an_error(ros_env, tmp_path, take_dir,
                                                                   long_take):
    terminal = Terminal(ros_env, tmp_path, '-p', f'take_dir:={take_dir}', '-p',
                        'start_paused:=true')
    try:
        deadline = time.monotonic() + 60
        while terminal.mode() == terminal.original:  # keys are being read
            assert time.monotonic() < deadline and terminal.process.poll() is None
            time.sleep(0.01)
        terminal.process.send_signal(signal.SIGTERM)
        assert terminal.wait() == 0
        assert terminal.mode() == terminal.original
    finally:
        terminal.close()
    out = tmp_path / 'rec'
    out.mkdir()
    # The recording fails mid-take (uncompressed 4 MB chunks, a 5 MB file size limit).
    failing = Terminal(ros_env, tmp_path, '-p', f'take_dir:={long_take}', '-p',
                       f'record:={out / "x.mcap"}', '-p', 'record_compression:=none',
                       limit_file_size=5_000_000)
    try:
        assert failing.wait() == 1  # the recording failed: playback stopped
        assert failing.mode() == failing.original
        assert b'recording failed' in failing.shown
    finally:
        failing.close()


def test_no_keys_and_no_terminal_change_when_the_node_does_not_own_the_terminal(
        ros_env, tmp_path, take_dir):
    leader, follower = pty.openpty()
    original = termios.tcgetattr(follower)
    try:
        # stdin is a terminal, but not this process's controlling one (as with `&`, or a
        # launch file): nothing of it changes, no keys are read, no key map is printed.
        process = subprocess.run([MPI08, 'playback', '--ros-args', '-p',
                                  f'take_dir:={take_dir}', '-p', 'end_frame:=3'],
                                 stdin=follower, capture_output=True, text=True, env=ros_env,
                                 start_new_session=True, timeout=120)
        assert process.returncode == 0, process.stderr
        assert termios.tcgetattr(follower) == original
        assert 'keys:' not in process.stderr
        assert '\r' not in process.stderr  # no status line in a log that is not a terminal
    finally:
        os.close(follower)
        os.close(leader)


REPO = Path(__file__).resolve().parents[1]
TRACKER = REPO / 'docs' / 'examples' / 'lock_step_tracker.py'


def test_the_lock_step_tracker_example_gets_every_frame_at_its_own_speed(ros_env, tmp_path,
                                                                         demo_dir):
    """The docs' tracker, 100 ms a frame (4x slower than the take) on the demo take's 1 MB
    masks at rate 1: lock-step loses none of its 80 frames, in order, no timeout."""
    import sys

    tracker = subprocess.Popen([sys.executable, str(TRACKER), '80'], env=ros_env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = NodeProcess(ros_env, tmp_path, take_dir=demo_dir, pace_topic='tracker/done',
                       wait_for_subscribers=1)
    try:
        assert node.wait(240) == 0, node.log
        out, err = tracker.communicate(timeout=60)
        count, _, *stamps = out.split()
        assert int(count) == 80, err
        stamps = [int(s) for s in stamps]
        assert all(b - a == 25_000_000 for a, b in zip(stamps, stamps[1:]))  # every frame
        assert 'frames paced by /tracker/done, 0 timeouts' in node.log, node.log
    finally:
        tracker.kill()
        tracker.wait(10)
        node.close()
