"""Join the parts of one sample that arrive on different topics, by their stamp.

The simulator publishes sample k on several topics with the same stamp k·T (docs/TOPICS.md).
The controller needs the displacement and the velocity of a sample to answer it; the monitor's
live classifier needs the displacement, the velocity and the shaft phase.  The parts arrive in
any order, and a part may never come (a dropped or refused message), so :class:`StampJoin`
keeps the half-joined samples by stamp, at most ``max_pending`` of them (the oldest goes first),
and hands out a sample once all its parts are in.  A resent sample is joined again.  A part that
comes again while its sample waits is ignored: the first one is kept (a resend carries the same
values; other values are a second publisher's, which sends after it saw the simulator's).
:meth:`StampJoin.clear` forgets the half-joined samples (a restarted simulator: a new run).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from typing import Any


class StampJoin:
    """Collects ``parts`` per stamp; :meth:`add` returns ``{part: value}`` once a stamp has them all."""

    def __init__(self, parts: Iterable[str], max_pending: int):
        self.parts = tuple(parts)
        if len(set(self.parts)) != len(self.parts) or not self.parts:
            raise ValueError(f"parts: expected distinct part names, got {self.parts!r}")
        if max_pending < 1:
            raise ValueError(f"max_pending: expected >= 1, got {max_pending!r}")
        self.max_pending = int(max_pending)
        self.pending: dict[Hashable, dict[str, Any]] = {}  # in arrival order of each stamp's first part
        self.evicted = 0  # half-joined samples dropped to keep memory bounded

    def __len__(self) -> int:
        return len(self.pending)

    def add(self, part: str, stamp: Hashable, value) -> dict[str, Any] | None:
        """Part ``part`` of the sample stamped ``stamp`` arrived (a repeat while it waits is ignored).
        Returns the sample's parts once all are in (and forgets it), else None."""
        if part not in self.parts:
            raise KeyError(f"{part!r}: not one of {', '.join(self.parts)}")
        got = self.pending.get(stamp)
        if got is None:
            got = self.pending[stamp] = {}
        got.setdefault(part, value)
        if len(got) == len(self.parts):
            return self.pending.pop(stamp)
        while len(self.pending) > self.max_pending:
            self.pending.pop(next(iter(self.pending)))
            self.evicted += 1
        return None

    def clear(self) -> None:
        """Forget every half-joined sample (a new run of the simulator)."""
        self.pending.clear()
