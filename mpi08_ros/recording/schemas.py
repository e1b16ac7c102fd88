"""Message definitions and type hashes, read from the installed interface packages.

The schema text of a type is built the way rosbag2 (Jazzy) builds it
(``LocalMessageDefinitionSource``): the type's own ``.msg`` file, then for each
dependency -- depth first, the dependencies of a type in sorted order, each
type once -- a newline, a line of 80 ``=``, ``MSG: <type as the .msg spells it>``
and that type's ``.msg`` text. Files are looked up in the ament index prefixes
(``AMENT_PREFIX_PATH``) and then in this Python environment's ``share/``.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from mpi08_ros.errors import SchemaError

_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string'}
SEPARATOR = '=' * 80 + '\n'


class DefinitionNotFound(SchemaError):
    """No installed interface file for a message type."""


#: Interface files we carry for packages a pip-only install lacks: tf2_msgs/msg/TFMessage
#: (upstream geometry2's .msg text and the type description with its RIHS01 hash, as
#: rosidl generates them; test_schemas.py recomputes the hash from the .msg).
VENDORED_PREFIX = Path(__file__).resolve().parent / 'vendored'


def share_prefixes() -> list[Path]:
    """Where interface packages are installed: ament prefixes, sys.prefix, then vendored files.

    The files vendored here are used only where a package is not installed.
    """
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    prefixes.append(VENDORED_PREFIX)
    return prefixes


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], parts[1]
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    raise DefinitionNotFound(f'not a message type name: {type_name!r}')


def interface_file(type_name: str, suffix: str) -> Path:
    """The installed ``share/<pkg>/msg/<Type><suffix>`` file of a type."""
    package, name = _split(type_name)
    for prefix in share_prefixes():
        candidate = prefix / 'share' / package / 'msg' / f'{name}{suffix}'
        if candidate.is_file():
            return candidate
    raise DefinitionNotFound(f'{package}/msg/{name}{suffix} is not installed under '
                             f'{", ".join(str(p) for p in share_prefixes())}')


@functools.lru_cache(maxsize=None)
def _msg_text(type_name: str) -> tuple[str, tuple[str, ...]]:
    package, _ = _split(type_name)
    text = interface_file(type_name, '.msg').read_bytes().decode('utf-8')
    dependencies = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        dependencies.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return text, tuple(sorted(dependencies))


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` schema text of ``pkg/msg/Type``, as rosbag2 writes it."""
    seen: set[str] = set()

    def append(name: str) -> str:
        text, dependencies = _msg_text(name)
        out = text
        for dependency in dependencies:
            if dependency not in seen:
                seen.add(dependency)
                out += '\n' + SEPARATOR + f'MSG: {dependency}\n' + append(dependency)
        return out

    return append(type_name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type description hash of ``pkg/msg/Type`` ('' if unknown)."""
    try:
        path = interface_file(type_name, '.json')
    except DefinitionNotFound:
        return ''
    package, name = _split(type_name)
    full = f'{package}/msg/{name}'
    for entry in json.loads(path.read_text()).get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry.get('hash_string', ''))
    return ''
