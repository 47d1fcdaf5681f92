"""Typed config <-> ROS parameters of the nodes.

A node declares `config_file` (read-only: the controller YAML, '' = the built-in defaults,
which config/controller.yaml mirrors) and, for the config sections it uses, one ROS parameter
per field of the typed `ControllerConfig`, named `controller.<section>.<field>`, whose
default is the file's value and whose descriptor carries the field's doc, unit and range.
Overrides (params file, `-p`) win over the file. The typed config is then built and
validated by the core (`coni_tracker.params`); `set_parameters` on a `controller.*` parameter
is validated the same way, and refused with a reason that names the parameter.
"""
from __future__ import annotations

import dataclasses
import typing

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node

from coni_tracker.config import ControllerConfig, load_controller_config
from coni_tracker.params import ConfigError, load, replace

PREFIX = 'controller.'


class StartupError(RuntimeError):
    """A node cannot start (bad parameter or config); the message names the parameter."""


# -- typed config <-> ROS parameters -----------------------------------------------------------
def config_fields(cls=ControllerConfig, prefix: str = ''):
    """(dotted name, metadata, type hint) of every leaf field of a config dataclass."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        name = f'{prefix}{f.name}'
        if dataclasses.is_dataclass(hint):
            yield from config_fields(hint, f'{name}.')
        else:
            yield name, f.metadata, hint


def _get(cfg, dotted: str):
    for part in dotted.split('.'):
        cfg = getattr(cfg, part)
    return cfg


def _ros_value(value):
    """Config value -> ROS parameter value (tuples become lists of float/int/str)."""
    if isinstance(value, tuple):
        return list(value)
    return value


def _config_value(value):
    """ROS parameter value -> config value (array.array and lists become lists)."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return list(value.tolist() if hasattr(value, 'tolist') else value)
    return value


def descriptor(description: str, *, lo=None, hi=None, kind=float, choices=None,
               read_only: bool = False, unit: str = '') -> ParameterDescriptor:
    """ParameterDescriptor with the description, unit, choices and a range for scalars."""
    text = description
    if unit:
        text += f' [{unit}]'
    constraints = []
    d = ParameterDescriptor(description=text, read_only=read_only)
    if choices:
        constraints.append(f'one of {list(choices)}')
    if lo is not None and hi is not None:
        if kind is float:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
        elif kind is int:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        elif kind == 'array':  # per element, checked by the core
            constraints.append(f'each element in [{lo}, {hi}]')
    d.additional_constraints = '; '.join(constraints)
    return d


def field_descriptor(meta, hint, read_only: bool = False) -> ParameterDescriptor:
    """The descriptor of one typed-config field (`coni_tracker.params.param` metadata: doc,
    unit, range, choices; a tuple hint is an array parameter)."""
    kind = 'array' if typing.get_origin(hint) is tuple else hint
    return descriptor(meta.get('doc', ''), lo=meta.get('lo'), hi=meta.get('hi'), kind=kind,
                      choices=meta.get('choices'), unit=meta.get('unit', ''),
                      read_only=read_only)


def declare_config(node: Node, cls, settable=()):
    """One ROS parameter per field of the flat config dataclass `cls` (its default, its
    descriptor; read-only unless named in `settable`); the validated config from their
    values (overrides included). Raises StartupError naming a refused parameter."""
    values, defaults = {}, cls()
    for name, meta, hint in config_fields(cls):
        array = typing.get_origin(hint) is tuple
        value = node.declare_parameter(
            name, _ros_value(getattr(defaults, name)),
            field_descriptor(meta, hint, name not in settable)).value
        values[name] = list(value) if array else value
    try:
        return load(cls, values)
    except ConfigError as exc:
        raise StartupError(f'parameter {exc}') from None


class ConfigParameters:
    """The typed controller config of one node, as `config_file` + `controller.*` parameters.

    `sections` are the top-level `ControllerConfig` fields this node uses (e.g. ('preprocess',)).
    `cfg` is the validated config; `on_change(cfg)` is called after a successful
    set_parameters on a `controller.*` parameter.
    """

    def __init__(self, node: Node, sections: tuple[str, ...], on_change=None):
        self.node = node
        self.on_change = on_change
        path = node.declare_parameter(
            'config_file', '', descriptor('controller YAML (nested, config/controller.yaml '
                                          'format); empty: built-in defaults',
                                          read_only=True)).value
        try:
            base = load_controller_config(path or None)
        except ConfigError as exc:
            raise StartupError(f'parameter config_file: {exc}') from None
        self.config_file = path
        self.names: list[str] = []
        for dotted, meta, hint in config_fields():
            if dotted.split('.')[0] not in sections:
                continue
            node.declare_parameter(PREFIX + dotted, _ros_value(_get(base, dotted)),
                                   field_descriptor(meta, hint))
            self.names.append(dotted)
        known = {dotted for dotted, _, _ in config_fields()}
        for name in getattr(node, '_parameter_overrides', {}):
            if name.startswith(PREFIX) and name[len(PREFIX):] not in known:
                raise StartupError(f'parameter {name}: no such controller setting')
        self.base = base
        try:
            self.cfg = self._build({})
        except ConfigError as exc:
            raise StartupError(f'parameter {PREFIX}{exc}') from None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def _build(self, changes: dict) -> ControllerConfig:
        values = {d: _config_value(self.node.get_parameter(PREFIX + d).value) for d in self.names}
        values.update(changes)
        return replace(self.base, **values)

    def _validate(self, params) -> SetParametersResult:
        changes = {p.name[len(PREFIX):]: _config_value(p.value) for p in params
                   if p.name.startswith(PREFIX)}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self._build(changes)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=f'{PREFIX}{exc}')
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        if not any(p.name.startswith(PREFIX) for p in params):
            return
        self.cfg = self._build({})
        if self.on_change is not None:
            self.on_change(self.cfg)


def declare(node: Node, name: str, default, description: str, *, lo=None, hi=None,
            unit: str = '', choices=None, read_only: bool = False):
    """Declare a node-level parameter with a descriptor; returns its (validated) value."""
    kind = int if isinstance(default, int) and not isinstance(default, bool) else float
    d = descriptor(description, lo=lo, hi=hi, kind=kind, choices=choices,
                   read_only=read_only, unit=unit)
    value = node.declare_parameter(name, default, d).value
    if choices and value not in choices:
        raise StartupError(f'parameter {name}: {value!r} is not one of {list(choices)}')
    return value


def refuse_choices(choices: dict):
    """on-set callback refusing values outside `choices` ({name: allowed values})."""
    def check(params):
        for p in params:
            if p.name in choices and p.value not in choices[p.name]:
                return SetParametersResult(
                    successful=False,
                    reason=f'{p.name}: {p.value!r} is not one of {list(choices[p.name])}')
        return SetParametersResult(successful=True)
    return check


def refuse_changes(names):
    """on-set callback for parameters read once at start-up (the node would ignore a change)."""
    names = set(names)

    def check(params):
        for p in params:
            if p.name in names:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is read at start-up only')
        return SetParametersResult(successful=True)
    return check
