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
    """Declare one ROS parameter per option and return the values.

    Each parameter's descriptor comes from its option, its default from ``defaults`` or
    the option's own; the values returned are the defaults or what ``--ros-args -p``, a
    params file or ``parameter_overrides`` set. The caller checks the values.

    Every parameter has a value once declared, so ``ros2 param get`` and ``ros2 param
    dump`` show them all: an empty array is declared typed and writable, set to ``[]``,
    then made read-only (rclpy cannot declare a typed empty array at once, and leaves an
    array declared by type only unset). An integer given for a double parameter
    (``-p rate:=2``, the commonest YAML slip) is taken as that double.

    Raises:
        OptionError: a value rclpy refuses (a wrong type, out of range), in our words
            where the option refuses it too (names the parameter and what is allowed).
    """
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy's, before declaration
    values = {}
    for option in options:
        override = overrides.get(option.name)
        if override is not None:
            overrides[option.name] = as_declared(option, override)
        default = defaults.get(option.name, option.default)
        array = option.kind in ('int_array', 'string_array')
        descriptor = parameter_descriptor(option)
        declared = default
        if array:  # declared by type (rclpy would type an empty list as bytes), set below
            declared = _PARAMETER_TYPES[option.kind][1]
            descriptor.read_only = False
        try:
            parameter = node.declare_parameter(option.name, declared, descriptor)
            if array and parameter.value is None:
                node.set_parameters([Parameter(option.name, _PARAMETER_TYPES[option.kind][1],
                                               list(default))])
            if array and not option.dynamic:
                node.set_descriptor(option.name, parameter_descriptor(option))
            parameter = node.get_parameter(option.name)
        except ParameterException as exc:
            raise _parameter_error(node, option, exc) from None
        value = parameter.value
        values[option.name] = default if value is None else (
            list(value) if array else value)
    return values


def as_declared(option: Option, parameter: Parameter) -> Parameter:
    """``parameter`` as ``option`` declares it: an integer for a double becomes the double.

    Anything else is left for the option's check (a double for an integer stays an error,
    in our words).
    """
    if (option.kind == 'double' and parameter.type_ == Parameter.Type.INTEGER and
            not isinstance(parameter.value, bool)):
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    return parameter


def doubles_from_integers(options: Sequence[Option]):
    """A pre-set callback that takes an integer set for a double parameter as that double.

    It is for ``Node.add_pre_set_parameters_callback``; the integer comes from e.g.
    ``ros2 param set /node rate 2``.
    """
    by_name = {option.name: option for option in options}

    def convert(parameters: list[Parameter]) -> list[Parameter]:
        return [as_declared(by_name[p.name], p) if p.name in by_name else p
                for p in parameters]
    return convert


#: Parameters every rclpy node has, and the QoS overrides ROS reads itself.
_ROS_OWN = ('use_sim_time', 'start_type_description_service')


def unknown_overrides(node: Node, options: Sequence[Option]) -> list[str]:
    """One warning per ``-p`` name (or params-file entry) that is no parameter of the node.

    Each names the closest parameter (a misspelt ``-p rat:=2.0`` is otherwise ignored).
    """
    import difflib

    known = [option.name for option in options]
    warnings = []
    for name in sorted(getattr(node, '_parameter_overrides', {})):
        if name in known or name in _ROS_OWN or name.startswith('qos_overrides.'):
            continue
        close = difflib.get_close_matches(name, known, n=1)
        hint = f'; did you mean {close[0]}?' if close else ''
        warnings.append(f'{name!r} is not a parameter of {node.get_name()}, ignored{hint} '
                        f'(ros2 param list {node.get_fully_qualified_name()} lists them)')
    return warnings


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
