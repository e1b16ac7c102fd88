"""One source per option: the table in mpi08_ros.options drives the Python API, the
node's parameters and the commands' flags alike."""

from __future__ import annotations

import re
from dataclasses import fields

import pytest
import yaml

from mpi08_ros.cli import convert, info
from mpi08_ros.errors import OptionError
from mpi08_ros.options import (
    OPTIONS,
    PLAYBACK_PARAMETERS,
    STREAM_OPTIONS,
    TAKE_OPTIONS,
    StreamOptions,
    TakeOptions,
)

#: Every plain scalar YAML 1.1 (what rcl's parameter parser follows) reads as a bool.
YAML11_BOOLS = re.compile(r'y|Y|yes|Yes|YES|n|N|no|No|NO|true|True|TRUE|false|False|FALSE|'
                          r'on|On|ON|off|Off|OFF')


def test_take_and_stream_options_are_the_dataclass_fields():
    assert [f.name for f in fields(TakeOptions) if f.name != 'fps'] == [
        o.name for o in TAKE_OPTIONS]
    assert [f.name for f in fields(StreamOptions)] == [o.name for o in STREAM_OPTIONS]
    for option in TAKE_OPTIONS:
        value = getattr(TakeOptions(), option.name)
        assert value in (option.default, None, ()), option.name


@pytest.mark.parametrize('option', [o for o in OPTIONS.values() if o.choices],
                         ids=lambda o: o.name)
def test_no_allowed_value_is_a_yaml_bool_or_number(option):
    for value in option.choices:
        assert not YAML11_BOOLS.fullmatch(value), (option.name, value)
        assert isinstance(yaml.safe_load(value), str), (option.name, value)
        option.check(value)
    assert option.default in option.choices


def test_the_commands_offer_the_same_choices_and_defaults():
    for command in (convert.parser(), info.parser()):
        actions = {a.dest: a for a in command._actions}
        for option in TAKE_OPTIONS:
            action = actions[option.name]
            assert action.option_strings == [option.flag]
            assert action.default == option.default
            if option.choices:
                assert tuple(action.choices) == option.choices
    assert {o.name for o in PLAYBACK_PARAMETERS} >= {o.name for o in TAKE_OPTIONS}


def test_take_options_validate_and_normalise():
    options = TakeOptions(take='', views=[3, 1], mesh_file='', silhouette_files=['a.mat'])
    assert options.take is None and options.views == (3, 1) and options.mesh_file is None
    assert [p.name for p in options.silhouette_files] == ['a.mat']
    with pytest.raises(OptionError, match=r"^up_axis: 'x' is not one of"):
        TakeOptions(up_axis='x')
    with pytest.raises(OptionError, match=r'^fps: must be >= '):
        TakeOptions(fps=0)
    with pytest.raises(OptionError, match=r'^world_frame: '):
        StreamOptions(world_frame='has space')
