"""The house rules: every import of every module of the package follows tools/layers.py
(the table docs/architecture.md shows), lower rooms never import higher ones, and the
rooms without ROS import no ROS package -- checked by walking each module's syntax tree,
imports inside functions included (an import-linter in a few lines)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from tools.layers import FACADE_IMPORTS, ROOMS, room_of, subroom_of  # noqa: E402

PACKAGE = REPO / 'mpi08_ros'
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'sensor_msgs', 'geometry_msgs', 'std_msgs',
                'visualization_msgs', 'builtin_interfaces', 'rosgraph_msgs', 'tf2_msgs',
                'std_srvs', 'rosidl_parser', 'rosidl_runtime_py'}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in a module, however deep in it."""
    name = module_name(path)
    package = name.split('.') if path.name == '__init__.py' else name.split('.')[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                module = '.'.join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ''
            found.append((node.lineno, module))
            # ``from mpi08_ros import dataset`` names a subpackage
            found += [(node.lineno, f'{module}.{alias.name}') for alias in node.names
                      if (PACKAGE.parent / module.replace('.', '/') / alias.name).is_dir() or
                      (PACKAGE.parent / module.replace('.', '/') / f'{alias.name}.py').exists()]
    return found


MODULES = sorted(PACKAGE.rglob('*.py'))


def test_every_room_of_the_tree_is_in_the_table():
    rooms = {room_of(module_name(path)) for path in MODULES} - {'api'}
    assert rooms == set(ROOMS), rooms ^ set(ROOMS)


@pytest.mark.parametrize('path', MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_follow_the_table(path):
    name = module_name(path)
    room = room_of(name)
    allowed = set(FACADE_IMPORTS) if room == 'api' else {room, *ROOMS[room][1]}
    ros = room in ('api',) or ROOMS[room][2]
    problems = []
    for line, module in imports(path):
        top = module.split('.')[0]
        if top in ROS_PACKAGES and not (room != 'api' and ros):
            problems.append(f'line {line}: {module} (no ROS in {room})')
        if top != 'mpi08_ros' or module == 'mpi08_ros':
            continue
        target = room_of(module)
        if target == 'api':
            continue
        if target not in allowed:
            problems.append(f'line {line}: {module} ({room} may not import {target})')
        mine, theirs = subroom_of(name), subroom_of(module)
        if (mine and theirs and target == room and mine != theirs and
                theirs != 'cli._common'):
            problems.append(f'line {line}: {module} ({mine} may not import {theirs})')
    assert problems == [], problems


def test_upward_arrows_are_zero():
    # The order of the table is the order of the layers: nothing imports a later room,
    # except the facade and the commands, which sit on top.
    order = list(ROOMS)
    for room, (_, allowed, _) in ROOMS.items():
        assert all(order.index(other) < order.index(room) for other in allowed), room


def test_geometry_imports_no_dataset_at_run_time():
    code = ('import sys, mpi08_ros.geometry; '
            'print(sorted(m for m in sys.modules if m.startswith("mpi08_ros.")))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    loaded = eval(result.stdout)  # a list literal of module names
    assert loaded and all(m.startswith(('mpi08_ros.geometry', 'mpi08_ros.errors',
                                        'mpi08_ros.options')) for m in loaded), loaded


def test_the_rooms_without_ros_load_none():
    code = ('import sys, mpi08_ros.dataset, mpi08_ros.demo.synthetic, mpi08_ros.preview, '
            'mpi08_ros.scoring; print(sorted(m for m in sys.modules if m.split(".")[0] in '
            f'{sorted(ROS_PACKAGES)}))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == '[]'


def test_the_messages_room_never_builds_a_node():
    for path in (PACKAGE / 'messages').glob('*.py'):
        text = path.read_text()
        assert 'rclpy.node' not in text and 'create_node' not in text, path


def test_architecture_doc_shows_the_table():
    from tools.layers import markdown_table

    assert markdown_table() in (REPO / 'docs' / 'architecture.md').read_text()
