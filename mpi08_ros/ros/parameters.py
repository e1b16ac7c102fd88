"""ROS parameters from options: descriptors, declaration and our own error words.

Shared by the ``playback`` and ``visual_hull`` nodes, so that every node of the package
declares its parameters the same way from :mod:`mpi08_ros.options` (the one source of
types, defaults, ranges and allowed values).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from mpi08_ros.errors import OptionError
from mpi08_ros.options import Option, describe_value

#: Option kind -> (descriptor type, the rclpy type an empty array is declared with).
_PARAMETER_TYPES = {
    'string': (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    'bool': (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    'int': (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    'double': (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    'int_array': (ParameterType.PARAMETER_INTEGER_ARRAY, Parameter.Type.INTEGER_ARRAY),
    'string_array': (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}


def parameter_descriptor(option: Option) -> ParameterDescriptor:
    """The ROS descriptor of an option: type, description, constraints, read-only."""
    descriptor = ParameterDescriptor(description=option.help,
                                     type=_PARAMETER_TYPES[option.kind][0],
                                     read_only=not option.dynamic)
    if option.choices:
        descriptor.additional_constraints = 'one of: ' + ', '.join(option.choices)
    if option.kind == 'double' and option.minimum is not None and option.maximum is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(option.minimum), to_value=float(option.maximum))]
    if option.kind == 'int' and option.minimum is not None and option.maximum is not None:
        descriptor.integer_range = [IntegerRange(
            from_value=int(option.minimum), to_value=int(option.maximum), step=1)]
    return descriptor


def declare_options(node: Node, options: Sequence[Option],
                    defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Declare one ROS parameter per option (descriptor from the option, default from
    ``defaults`` or the option's own) and return the values: the defaults, or what
    ``--ros-args -p`` / ``parameter_overrides`` set. The caller checks the values.

    Raises:
        OptionError: a value rclpy refuses (a wrong type, out of range), in our words
            where the option refuses it too (names the parameter and what is allowed).
    """
    values = {}
    for option in options:
        default = defaults.get(option.name, option.default)
        declared = default
        if isinstance(default, (list, tuple)):  # rclpy needs the type of an empty array
            declared = list(default) if default else _PARAMETER_TYPES[option.kind][1]
        try:
            parameter = node.declare_parameter(option.name, declared,
                                               parameter_descriptor(option))
        except ParameterException as exc:
            raise _parameter_error(node, option, exc) from None
        values[option.name] = default if parameter.value is None else parameter.value
    return values


def _parameter_error(node: Node, option: Option, exc: ParameterException) -> OptionError:
    override = getattr(node, '_parameter_overrides', {}).get(option.name)
    if override is not None:
        try:
            option.check(override.value)
        except OptionError as error:
            return error
    text = str(exc)
    return option.error(text.split('Reason: ')[-1] if 'Reason: ' in text else text)


def _default_text(option: Option) -> str:
    return f"'{option.default}'" if option.kind == 'string' else describe_value(option.default)


def parameter_table(options: Sequence[Option]) -> str:
    """The parameter table of a node's ``--help``: one line per parameter."""
    lines = []
    for option in options:
        allowed = f' [{" | ".join(option.choices)}]' if option.choices else ''
        lines.append(f'  {option.name:<30} {option.kind:<12} default {_default_text(option):<14} '
                     f'{option.help}{allowed}')
    return '\n'.join(lines) + '\n'
