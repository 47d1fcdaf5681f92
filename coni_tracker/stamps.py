"""Time order of a measurement stream, robust to one poisoned stamp and to a restarted clock.

A stream's samples must come in time order: a sample stamped at or before the last accepted
one is refused. Refusing alone locks a stream out for good after one stamp far in the future
(every later, valid sample is "older"), and after a source whose clock restarted. So a run of
`rebase_after` consecutive refused stamps that increase among themselves is taken as the
stream's time base: the last of them is accepted and the caller starts its filters afresh.
"""
from __future__ import annotations

REFUSED, ACCEPTED, REBASED = 0, 1, 2


class StampOrder:
    """`accept(t)` -> REFUSED, ACCEPTED or REBASED (accepted as a new time base)."""

    def __init__(self, rebase_after: int = 20):
        self.rebase_after = rebase_after
        self.last: float | None = None
        """The last accepted stamp."""
        self.rebased = 0
        """How often the stream was taken onto a new time base."""
        self._run = 0
        self._run_last: float | None = None

    def accept(self, t: float) -> int:
        if self.last is None or t > self.last:
            self.last, self._run, self._run_last = t, 0, None
            return ACCEPTED
        self._run = self._run + 1 if self._run_last is not None and t > self._run_last else 1
        self._run_last = t
        if self._run < self.rebase_after:
            return REFUSED
        self.last, self._run, self._run_last = t, 0, None
        self.rebased += 1
        return REBASED

    def reset(self) -> None:
        self.last, self._run, self._run_last = None, 0, None


__all__ = ['ACCEPTED', 'REBASED', 'REFUSED', 'StampOrder']
