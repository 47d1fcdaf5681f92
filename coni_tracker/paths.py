"""Where the package's shipped files are: config/ (parameters, controller configs, scenarios,
the launch settings) in the source tree, or installed under <prefix>/share/coni_tracker/ by
colcon (the prefixes of AMENT_PREFIX_PATH, as ament_index finds packages) or pip (sys.prefix).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = 'coni_tracker'
SOURCE_CONFIG = Path(__file__).resolve().parents[1] / 'config'
"""config/ of a source checkout (also an editable install's)."""


def config_dir() -> Path:
    """The package's config/: the source tree's when it is there, else the first installed
    share/coni_tracker/config along AMENT_PREFIX_PATH, then sys.prefix."""
    if (SOURCE_CONFIG / 'ros_params.yaml').exists():
        return SOURCE_CONFIG
    for prefix in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]:
        candidate = Path(prefix) / 'share' / PACKAGE / 'config'
        if prefix and (candidate / 'ros_params.yaml').exists():
            return candidate
    return SOURCE_CONFIG


def scenario_dir() -> Path:
    """The shipped scenarios (config/scenarios)."""
    return config_dir() / 'scenarios'
