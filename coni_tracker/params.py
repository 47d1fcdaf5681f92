"""Typed, range-checked parameters: dataclasses loaded from nested mappings (YAML).

A field made with `param(default, lo, hi, unit, doc)` carries its range, unit and description;
`load(cls, mapping)` builds the dataclass, rejecting unknown keys and out-of-range values with
an error that names the dotted key. ROS nodes read the same metadata for their descriptors.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from pathlib import Path

import yaml


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names the dotted key."""


def param(default, lo=None, hi=None, unit='', doc='', choices=None):
    """A dataclass field with range [lo, hi] (inclusive, per element for vectors) and docs."""
    meta = {'lo': lo, 'hi': hi, 'unit': unit, 'doc': doc, 'choices': choices}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def section(cls):
    """A nested dataclass field defaulting to `cls()`."""
    return dataclasses.field(default_factory=cls, metadata={'doc': cls.__doc__ or ''})


def _check_scalar(key: str, value, kind, meta):
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{key}: expected true/false, got {value!r}')
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f'{key}: expected a string, got {value!r}')
        choices = meta.get('choices')
        if choices and value not in choices:
            raise ConfigError(f'{key}: {value!r} is not one of {list(choices)}')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{key}: expected a number, got {value!r}')
    if kind is int and not float(value).is_integer():
        raise ConfigError(f'{key}: expected an integer, got {value!r}')
    value = kind(value)
    if not math.isfinite(value):
        raise ConfigError(f'{key}: must be finite, got {value!r}')
    lo, hi = meta.get('lo'), meta.get('hi')
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        unit = f" {meta['unit']}" if meta.get('unit') else ''
        raise ConfigError(f'{key}: {value!r} outside [{lo}, {hi}]{unit}')
    return value


def _convert(key: str, value, hint, meta):
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ConfigError(f'{key}: expected a mapping, got {value!r}')
        return load(hint, value, key)
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = typing.get_args(hint)
        elem = args[0]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{key}: expected a list, got {value!r}')
        if args[-1] is not Ellipsis and len(value) != len(args):
            raise ConfigError(f'{key}: expected {len(args)} values, got {len(value)}')
        if dataclasses.is_dataclass(elem):
            return tuple(load(elem, v, f'{key}[{i}]') for i, v in enumerate(value))
        return tuple(_check_scalar(f'{key}[{i}]', v, elem, meta) for i, v in enumerate(value))
    return _check_scalar(key, value, hint, meta)


def _deep_merge(base: dict, over: Mapping) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, Mapping) and isinstance(
            out.get(k), dict) else v
    return out


def load(cls, mapping: Mapping | None, where: str = ''):
    """Build dataclass `cls` from `mapping`; missing keys take defaults, unknown keys raise."""
    mapping = mapping or {}
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        dotted = ', '.join(f'{where}.{k}' if where else str(k) for k in unknown)
        raise ConfigError(f'unknown key(s): {dotted} (known: {", ".join(fields)})')
    kwargs = {}
    for name, value in mapping.items():
        key = f'{where}.{name}' if where else name
        field = fields[name]
        if dataclasses.is_dataclass(hints[name]) and isinstance(value, Mapping):
            # a partial section overrides this field's own default, not the section class's
            value = _deep_merge(to_dict(field.default_factory()), value)
        kwargs[name] = _convert(key, value, hints[name], field.metadata)
    obj = cls(**kwargs)
    check = getattr(obj, 'validate', None)
    if check is not None:
        try:
            check()
        except ValueError as exc:
            raise ConfigError(f'{where or cls.__name__}: {exc}') from None
    return obj


def load_yaml(cls, path: str | Path, where: str = ''):
    """Load dataclass `cls` from a YAML file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such file') from None
    except IsADirectoryError:
        raise ConfigError(f'{path}: a directory, not a YAML file') from None
    except OSError as exc:
        raise ConfigError(f'{path}: {exc.strerror}') from None
    except UnicodeDecodeError:
        raise ConfigError(f'{path}: not UTF-8 text, so not a YAML file') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: invalid YAML: {exc}') from None
    if data is not None and not isinstance(data, Mapping):
        raise ConfigError(f'{path}: top level must be a mapping')
    try:
        return load(cls, data, where)
    except ConfigError as exc:
        raise ConfigError(f'{path}: {exc}') from None


def to_dict(obj) -> dict:
    """Nested plain-Python dict of a config dataclass (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            value = to_dict(value)
        elif isinstance(value, tuple):
            value = [to_dict(v) if dataclasses.is_dataclass(v) else v for v in value]
        out[f.name] = value
    return out


def replace(obj, **changes):
    """Validated copy of a config with dotted-path changes: replace(cfg, **{'mpc.horizon': 30})."""
    data = to_dict(obj)
    for dotted, value in changes.items():
        *heads, last = dotted.split('.')
        node = data
        for head in heads:
            node = node[head]
        if last not in node:
            raise ConfigError(f'unknown key: {dotted}')
        node[last] = list(value) if isinstance(value, tuple) else value
    return load(type(obj), data)
