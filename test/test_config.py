"""Typed config: defaults equal the shipped YAML, unknown keys and bad values name the key."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from coni_tracker.config import ControllerConfig, VehicleConfig, load_controller_config
from coni_tracker.params import ConfigError, load, replace, to_dict

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_yaml_equals_dataclass_defaults():
    data = yaml.safe_load((ROOT / 'config' / 'controller.yaml').read_text())
    assert data == to_dict(ControllerConfig())
    assert load_controller_config(ROOT / 'config' / 'controller.yaml') == ControllerConfig()


@pytest.mark.parametrize('mapping, key', [
    ({'mpc': {'horizn': 30}}, 'mpc.horizn'),
    ({'mpc': {'horizon': 1}}, 'mpc.horizon'),
    ({'mpc': {'horizon': 10, 'control_horizon': 20}}, 'mpc'),
    ({'variant': 'best'}, 'variant'),
    ({'scheduling': {'r': {'min': [1.0, 1.0, 1.0]}}}, 'scheduling.r'),
    ({'vehicle': {'thrust_min': 'low'}}, 'vehicle.thrust_min'),
    ({'preprocess': {'lever_arm': [0.0, 0.0]}}, 'preprocess.lever_arm'),
    ({'ukf': {'sigma_a': float('nan')}}, 'ukf.sigma_a'),
])
def test_bad_values_name_the_key(mapping, key):
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        load(ControllerConfig, mapping)


def test_partial_section_keeps_other_defaults_and_replace_validates():
    cfg = load(ControllerConfig, {'scheduling': {'r': {'min': [0.01, 0.01, 0.01]}}})
    assert cfg.scheduling.r.max == ControllerConfig().scheduling.r.max
    assert replace(cfg, **{'mpc.horizon': 30}).mpc.horizon == 30
    with pytest.raises(ConfigError):
        replace(cfg, **{'mpc.horizon': -3})


@pytest.mark.parametrize('variant, flags', [
    ('full', (True, True, True)), ('no_ukf', (False, True, True)),
    ('no_aw', (True, False, True)), ('no_comp', (True, True, False)),
    ('mpc_only', (False, False, False))])
def test_variants_are_switches(variant, flags):
    cfg = load(ControllerConfig, {'variant': variant})
    assert (cfg.use_ukf, cfg.adaptive_weights, cfg.compensation) == flags


@pytest.mark.parametrize('thrust, rates, ok', [
    (9.81, (0.0, 0.0, 0.0), True),
    (2.0, (6.0, -6.0, 3.0), True),                    # on every limit
    (1.99, (0.0, 0.0, 0.0), False), (20.01, (0.0, 0.0, 0.0), False),
    (9.81, (6.01, 0.0, 0.0), False), (9.81, (0.0, -6.01, 0.0), False),
    (9.81, (0.0, 0.0, 3.01), False),
    (float('nan'), (0.0, 0.0, 0.0), False), (9.81, (0.0, float('inf'), 0.0), False),
    (9.81, (0.0, 0.0), False), (9.81, np.zeros((3, 3)), False), (9.81, None, False),
])
def test_the_vehicle_admits_only_setpoints_within_its_limits(thrust, rates, ok):
    assert VehicleConfig().admits(thrust, rates) is ok
