"""Progress bars of the tools on stderr: tqdm, redrawn at most every 10 s when stderr is not a
terminal (a log file gets a line now and then, not one per update)."""
from __future__ import annotations

import sys

from tqdm import tqdm

LOG_INTERVAL = 10.0
"""Least seconds between two progress lines when stderr is a file or a pipe."""


def progress_bar(**kwargs) -> tqdm:
    """tqdm on stderr with `kwargs`; in a log, no redraws closer than LOG_INTERVAL."""
    if not sys.stderr.isatty():
        kwargs.setdefault('mininterval', LOG_INTERVAL)
        kwargs.setdefault('maxinterval', LOG_INTERVAL)
    return tqdm(file=sys.stderr, **kwargs)
