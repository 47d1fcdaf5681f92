"""The autopilot's sample times on the companion's clock, from the messages' own stamps.

A MAVLink message stamped t_ap (time_boot_ms, time_usec) on the autopilot's clock arrives at
t_local = t_ap + offset(t) + delay, with delay >= 0 the transport and scheduling delay. The
least delayed messages trace the lower envelope of t_local - t_ap, and that envelope is the
offset. The two clocks drift apart (a crystal's tolerance; PX4 SITL's lockstep clock runs
about 0.45 % slow against the wall clock, 4.5 ms per second), so the offset is a line:

    bins of BIN seconds keep the least (t_local - t_ap) and its t_ap; over the last
    `window` seconds a line through those minima (least squares) is the offset, and
    sample time = t_ap + offset(t_ap).

The age of a message, t_local - sample time, is its delay beyond the least delayed ones (on
loopback or a fast serial link that floor is well under a millisecond). Until two bins exist
the offset is the least difference seen. A jump back of the autopilot clock by more than
`REBOOT_JUMP` (a reboot) restarts the estimate.
"""
from __future__ import annotations

from collections import deque

REBOOT_JUMP = 1.0
"""[s] an autopilot stamp this much older than the newest one seen means a reboot."""
BIN = 0.5
"""[s] of autopilot time per envelope point."""


class AutopilotClock:
    """Drifting offset from the lower envelope of (local - autopilot) times (see above)."""

    def __init__(self, window: float = 10.0):
        self.window = float(window)
        self._bins: deque[list[float]] = deque()     # [bin index, t_ap, least local - ap]
        self._line: tuple[float, float] | None = None   # offset = a + b (t_ap - t_ref)
        self._t_ref = 0.0
        self._newest_ap: float | None = None
        self.restarts = 0

    def observe(self, t_ap: float, t_local: float) -> float:
        """Take one message's autopilot stamp and local arrival time [s]; return its sample
        time on the local clock."""
        if self._newest_ap is not None and t_ap < self._newest_ap - REBOOT_JUMP:
            self._bins.clear()
            self._line, self._newest_ap = None, None
            self.restarts += 1
        if self._newest_ap is None or t_ap > self._newest_ap:
            self._newest_ap = t_ap
        d = t_local - t_ap
        k = int(t_ap // BIN)
        bins = self._bins
        if bins and bins[-1][0] == k:
            if d < bins[-1][2]:
                bins[-1][1:] = [t_ap, d]
        elif not bins or k > bins[-1][0]:
            bins.append([k, t_ap, d])
            while bins[0][0] < k - self.window / BIN:
                bins.popleft()
            self._fit()
        return t_ap + self._offset_at(t_ap, d)

    def _fit(self) -> None:
        """The line through the complete bins' minima (the newest bin is still filling)."""
        done = list(self._bins)[:-1]
        if len(done) < 2:
            self._line = None
            return
        self._t_ref = done[-1][1]
        n = len(done)
        ts = [b[1] - self._t_ref for b in done]
        ds = [b[2] for b in done]
        t_mean, d_mean = sum(ts) / n, sum(ds) / n
        stt = sum((t - t_mean) ** 2 for t in ts)
        b = sum((t - t_mean) * (x - d_mean) for t, x in zip(ts, ds, strict=True)) / stt
        a = d_mean - b * t_mean
        a -= max(a + b * t - x for t, x in zip(ts, ds, strict=True))   # under every minimum
        self._line = (a, b)

    def _offset_at(self, t_ap: float, d: float) -> float:
        if self._line is None:
            return min(b[2] for b in self._bins)
        a, b = self._line
        return min(a + b * (t_ap - self._t_ref), d)    # never a sample time after arrival

    @property
    def offset(self) -> float | None:
        """local - autopilot [s] at the newest stamp (None before the first message)."""
        if self._newest_ap is None:
            return None
        if self._line is None:
            return min(b[2] for b in self._bins)
        a, b = self._line
        return a + b * (self._newest_ap - self._t_ref)


__all__ = ['AutopilotClock']
