"""The autopilot's sample times on the companion's clock, from the messages' own stamps.

A MAVLink message stamped t_ap (time_boot_ms, time_usec) on the autopilot's clock arrives at
t_local = t_ap + offset + delay, with delay >= 0 the transport and scheduling delay. Over a
window the least delayed message bounds the offset from above, so

    offset = min over the window of (t_local - t_ap),      sample time = t_ap + offset,

and the age of a message, t_local - (t_ap + offset) >= 0, is its delay beyond the least
delayed one (on loopback or a fast serial link that floor is well under a millisecond). The
window slides, so a slow drift between the clocks (crystal tolerance, a companion clock that
slips, simulated time) is followed; a jump back of the autopilot clock by more than
`REBOOT_JUMP` (a reboot) restarts the estimate.
"""
from __future__ import annotations

from collections import deque

REBOOT_JUMP = 1.0
"""[s] an autopilot stamp this much older than the newest one seen means a reboot."""


class AutopilotClock:
    """Sliding-window minimum of (local - autopilot) times (see the module docstring)."""

    def __init__(self, window: float = 5.0):
        self.window = float(window)
        self._candidates: deque[tuple[float, float]] = deque()   # (local, local - ap), rising
        self._newest_ap: float | None = None
        self.restarts = 0

    def observe(self, t_ap: float, t_local: float) -> float:
        """Take one message's autopilot stamp and local arrival time [s]; return its sample
        time on the local clock."""
        if self._newest_ap is not None and t_ap < self._newest_ap - REBOOT_JUMP:
            self._candidates.clear()
            self.restarts += 1
            self._newest_ap = None
        if self._newest_ap is None or t_ap > self._newest_ap:
            self._newest_ap = t_ap
        c = self._candidates
        d = t_local - t_ap
        while c and c[-1][1] >= d:          # a later, smaller difference replaces larger ones
            c.pop()
        c.append((t_local, d))
        while c[0][0] < t_local - self.window:
            c.popleft()
        return t_ap + c[0][1]

    @property
    def offset(self) -> float | None:
        """local - autopilot [s] (None before the first message)."""
        return self._candidates[0][1] if self._candidates else None


__all__ = ['AutopilotClock']
