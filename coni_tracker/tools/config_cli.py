"""coni-tracker-config: print the default controller config as commented YAML, or check one.

    coni-tracker-config dump > my_controller.yaml
    coni-tracker-config check my_controller.yaml
"""
from __future__ import annotations

import argparse
import dataclasses
import sys

import yaml

from coni_tracker.config import ControllerConfig, load_controller_config
from coni_tracker.params import ConfigError


def _scalar(value) -> str:
    if isinstance(value, tuple):
        value = list(value)
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()


def commented_yaml(obj, indent: int = 0) -> str:
    """YAML of a config dataclass with each key's doc, unit and range as a comment."""
    pad = ' ' * indent
    lines = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        meta = f.metadata
        if dataclasses.is_dataclass(value):
            doc = (type(value).__doc__ or '').strip().splitlines()[0]
            lines.append(f'{pad}{f.name}:  # {doc}')
            lines.append(commented_yaml(value, indent + 2))
            continue
        note = []
        if meta.get('doc'):
            note.append(meta['doc'])
        if meta.get('unit'):
            note.append(f"[{meta['unit']}]")
        if meta.get('lo') is not None or meta.get('hi') is not None:
            note.append(f"range [{meta.get('lo')}, {meta.get('hi')}]")
        if meta.get('choices'):
            note.append(f"one of {list(meta['choices'])}")
        comment = f"  # {' '.join(note)}" if note else ''
        lines.append(f'{pad}{f.name}: {_scalar(value)}{comment}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='coni-tracker-config', description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    sub.add_parser('dump', help='print the defaults as commented YAML')
    check = sub.add_parser('check', help='validate a controller YAML')
    check.add_argument('file')
    args = p.parse_args(argv)
    if args.cmd == 'dump':
        print('# coni_tracker controller configuration (coni-tracker-config dump).')
        print('# Every key is optional; omitted keys keep these defaults.')
        print(commented_yaml(ControllerConfig()))
        return 0
    try:
        cfg = load_controller_config(args.file)
    except ConfigError as exc:
        print(f'coni-tracker-config: error: {exc}', file=sys.stderr)
        return 2
    print(f'{args.file}: ok (variant {cfg.variant})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
