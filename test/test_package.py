"""The ROS package: manifest, layout, layering, and a real colcon build."""

from __future__ import annotations

import ast
import configparser
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The verbs of ``mpi08``: each is also an executable of ``ros2 run mpi08_ros``.
EXECUTABLES = ('playback', 'convert', 'info', 'make_demo_take', 'preview', 'visual_hull',
               'evaluate')
#: Files installed to share/mpi08_ros/ (paths relative to the repository and the share directory).
INSTALLED_DATA = ('config/playback.yaml', 'config/mpi08.rviz', 'config/foxglove_layout.json',
                  'launch/playback.launch.py')


def test_package_xml_is_format_3_ament_python_and_parses_with_catkin_pkg():
    from catkin_pkg.package import parse_package

    package = parse_package(REPO / 'package.xml')
    package.validate()  # an invalid maintainer e-mail would fail here
    assert package.package_format == 3 and package.name == 'mpi08_ros'
    assert package.get_build_type() == 'ament_python'
    depends = {d.name for d in package.exec_depends}
    assert {'rclpy', 'sensor_msgs', 'geometry_msgs', 'visualization_msgs', 'std_msgs', 'std_srvs',
            'rosgraph_msgs', 'python3-numpy', 'python3-scipy', 'python3-h5py', 'launch',
            'launch_ros'} <= depends
    assert 'rviz2' not in depends  # optional: only `rviz:=true` starts it


def test_the_version_is_written_once_and_package_xml_agrees():
    from importlib.metadata import version

    from catkin_pkg.package import parse_package

    import mpi08_ros

    assert mpi08_ros.__version__ == version('mpi08_ros')
    assert parse_package(REPO / 'package.xml').version == mpi08_ros.__version__
    sources = [p for p in REPO.glob('mpi08_ros/**/*.py')
               if f"'{mpi08_ros.__version__}'" in p.read_text()]
    assert sources == []  # read from the metadata everywhere, never typed again


def test_the_venv_has_one_command_and_no_bare_convert_or_info():
    bin_dir = Path(sys.executable).parent
    assert (bin_dir / 'mpi08').exists()
    for name in EXECUTABLES:  # they would hide ImageMagick's convert and GNU info
        assert not (bin_dir / name).exists(), name
    from mpi08_ros.cli.main import VERBS

    assert set(VERBS) == set(EXECUTABLES)
    setup = (REPO / 'setup.py').read_text()
    assert f'VERBS = {EXECUTABLES!r}' in setup


def test_mpi08_lists_its_verbs_and_refuses_an_unknown_one():
    bin_dir = Path(sys.executable).parent
    listing = subprocess.run([str(bin_dir / 'mpi08'), '--help'], capture_output=True, text=True,
                             timeout=60)
    assert listing.returncode == 0
    assert all(f'  {verb} ' in listing.stdout for verb in EXECUTABLES), listing.stdout
    wrong = subprocess.run([str(bin_dir / 'mpi08'), 'conver', 'x'], capture_output=True,
                           text=True, timeout=60)
    assert wrong.returncode == 2 and 'did you mean convert?' in wrong.stderr
    assert 'Traceback' not in wrong.stderr


def test_setup_cfg_installs_executables_where_ros2_run_looks():
    config = configparser.ConfigParser()
    config.read(REPO / 'setup.cfg')
    assert config['develop']['script_dir'] == '$base/lib/mpi08_ros'
    assert config['install']['install_scripts'] == '$base/lib/mpi08_ros'
    assert (REPO / 'resource' / 'mpi08_ros').exists()


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name.split('.')[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split('.')[0])
    return found


ROS_MODULES = {'rclpy', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'visualization_msgs',
               'builtin_interfaces', 'rosgraph_msgs', 'tf2_msgs', 'std_srvs', 'rosidl_parser'}


def test_dataset_layer_imports_no_ros():
    for path in (REPO / 'mpi08_ros' / 'dataset').glob('*.py'):
        assert not imports_of(path) & ROS_MODULES, path
    code = ('import sys, mpi08_ros.dataset, mpi08_ros.demo.synthetic; '
            f'print(sorted(m for m in sys.modules if m.split(".")[0] in {sorted(ROS_MODULES)}))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == '[]'


def test_mapping_layer_never_builds_a_node():
    for path in (REPO / 'mpi08_ros' / 'mapping').glob('*.py'):
        assert 'rclpy' not in imports_of(path) or 'serialization' in path.read_text(), path
        assert 'Node' not in path.read_text().replace('NodeType', ''), path


@pytest.mark.slow
def test_colcon_build_installs_a_ros_package(tmp_path):
    workspace = tmp_path / 'ws'
    shutil.copytree(REPO, workspace / 'src' / 'mpi08_ros', ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', '__pycache__', '.pytest_cache', '*.egg-info',
        '.hypothesis', 'bench'))
    bin_dir = Path(sys.executable).parent
    env = dict(os.environ, PATH=f'{bin_dir}{os.pathsep}{os.environ.get("PATH", "")}')
    env.pop('AMENT_PREFIX_PATH', None)
    listed = subprocess.run([str(bin_dir / 'colcon'), 'list'], cwd=workspace, env=env,
                            capture_output=True, text=True, timeout=120)
    assert listed.returncode == 0, listed.stderr
    assert '(ros.ament_python)' in listed.stdout, listed.stdout
    built = subprocess.run([str(bin_dir / 'colcon'), 'build', '--event-handlers',
                            'console_cohesion+'], cwd=workspace, env=env, capture_output=True,
                           text=True, timeout=600)
    assert built.returncode == 0, built.stdout + built.stderr
    prefix = workspace / 'install' / 'mpi08_ros'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'mpi08_ros').exists()
    assert (prefix / 'share' / 'mpi08_ros' / 'package.xml').exists()
    # The parameter file, the views and the launch file, where the launch file and the
    # README look for them (ros2 launch finds launch files in share/<pkg>/launch).
    for source in INSTALLED_DATA:
        installed = prefix / 'share' / 'mpi08_ros' / source
        assert installed.is_file(), installed
        assert installed.read_bytes() == (REPO / source).read_bytes(), installed
    for name in EXECUTABLES + ('mpi08',):
        executable = prefix / 'lib' / 'mpi08_ros' / name
        assert executable.exists(), executable
        # As a ROS user would: source the workspace, then run the installed script.
        script = (f'source {workspace}/install/setup.bash && '
                  f'echo "AMENT=$AMENT_PREFIX_PATH" && {executable} --help')
        result = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True,
                                timeout=120)
        assert result.returncode == 0, result.stderr
        assert 'usage:' in result.stdout
        assert str(prefix) in result.stdout.splitlines()[0]
