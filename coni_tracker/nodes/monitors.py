"""Input monitors of the nodes: a stream's rate, age and drops, whether a tick's sample is
still to come (a stream's time order: `coni_tracker.stamps.StampOrder`).
"""
from __future__ import annotations

import statistics
import time
from collections import deque


class InputMonitor:
    """Arrival statistics of one input stream: accepted/dropped counts, rate, age, period.

    `stamp` is the message time (node clock base); rates are per second of message time and
    of wall time over the last diagnostics window; ages are of the source sample (stamp minus
    `lead`). `period` is the median of the last intervals
    between accepted stamps and `delay` the median of the last arrival delays (node clock at
    arrival minus stamp): together they decide whether a tick's input is still to come.
    """

    def __init__(self, name: str, timeout: float, lead: float = 0.0):
        self.name = name
        self.timeout = timeout
        self.lead = lead
        self.accepted = 0
        self.dropped = 0
        self.last: float | None = None
        self._intervals: deque[float] = deque(maxlen=9)
        self._delays: deque[float] = deque(maxlen=9)
        self._win_stamps: list[float] = []
        self._win_wall0 = time.monotonic()
        self._win_dropped = 0

    def reset(self) -> None:
        """Forget the stream's timing (after a time-base restart); counters are kept."""
        self.last = None
        self._intervals.clear()
        self._delays.clear()

    def accept(self, stamp: float, now: float | None = None) -> None:
        """A sample stamped `stamp`, arrived at node time `now` (None: not known)."""
        if self.last is not None and stamp > self.last:
            self._intervals.append(stamp - self.last)
        if now is not None:
            self._delays.append(now - stamp)
        self.last = stamp if self.last is None else max(self.last, stamp)
        self.accepted += 1
        self._win_stamps.append(stamp)

    def drop(self, n: int = 1) -> None:
        self.dropped += n
        self._win_dropped += n

    @property
    def period(self) -> float | None:
        return statistics.median(self._intervals) if self._intervals else None

    def live(self, now: float) -> bool:
        return self.last is not None and now - (self.last - self.lead) <= self.timeout

    def caught_up(self, t: float, now: float | None = None, wait: float = 0.0) -> bool:
        """True unless this stream is live and its sample for time t is still to come within
        `wait` seconds of node time `now`.

        The newest sample's source time is s = last - lead (`lead`: how far ahead of its
        source the stamp lies, e.g. a preview); the sample for t has arrived if the next one,
        expected at s + period, is after t (with a quarter-period tolerance for jitter). A
        stream whose samples arrive later than that (their measured arrival delay: a
        relative state as old as the autopilot's telemetry) is not waited for.
        """
        period = self.period
        if self.last is None or period is None:
            return True
        src = self.last - self.lead
        if t - src > self.timeout or src + period > t + 0.25 * period:
            return True
        if now is None or not self._delays:
            return False
        return self.last + period + statistics.median(self._delays) > now + wait

    def window(self, now: float) -> dict:
        """Statistics since the last call (the diagnostics window); resets the window."""
        wall = max(time.monotonic() - self._win_wall0, 1e-9)
        stamps = self._win_stamps
        span = (max(stamps) - min(stamps)) if len(stamps) > 1 else 0.0
        out = {
            f'{self.name} rate [Hz]': (len(stamps) - 1) / span if span > 0 else 0.0,
            f'{self.name} wall rate [Hz]': len(stamps) / wall,
            f'{self.name} age [s]': (now - self.last + self.lead) if self.last is not None
            else float('inf'),
            f'{self.name} accepted': self.accepted,
            f'{self.name} dropped': self.dropped,
            f'{self.name} dropped (window)': self._win_dropped,
        }
        self._win_stamps = []
        self._win_dropped = 0
        self._win_wall0 = time.monotonic()
        return out


class HalfPairs:
    """Pairs the two messages that carry one sample (twist and accel, imu and accel) by stamp.

    `add(key, index, msg)` files half `index` (0 or 1) of the sample stamped `key` [ns] and
    returns both halves once the pair is complete, else None. A completed pair drops the older
    incomplete ones (their other half was lost); more than `keep` incomplete ones drop the
    oldest. `unpaired` counts the dropped halves."""

    def __init__(self, keep: int = 16):
        self.keep = keep
        self.unpaired = 0
        self._open: dict[int, list] = {}

    def add(self, key: int, index: int, msg) -> tuple | None:
        pair = self._open.setdefault(key, [None, None])
        pair[index] = msg
        if pair[0] is None or pair[1] is None:
            if len(self._open) > self.keep:
                del self._open[min(self._open)]
                self.unpaired += 1
            return None
        del self._open[key]
        for old in [k for k in self._open if k < key]:
            del self._open[old]
            self.unpaired += 1
        return pair[0], pair[1]

    def clear(self) -> None:
        self._open.clear()
