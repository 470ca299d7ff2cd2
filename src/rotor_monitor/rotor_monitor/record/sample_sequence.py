"""Which samples k (stamps k·T) arrived on one topic, and what a stamp that cannot be one is.

The simulator stamps sample k with k·T on every state topic; :class:`SampleSequence` keeps a bit
per sample (a sliding window: memory does not grow with the run), so a k that never arrived is a
message lost, the newest k arriving again a lockstep resend, and a stamp that cannot be indexed
(negative, off the grid, implausibly far ahead, an old one replayed) is set aside by reason
(docs/RECORDING.md, "Stamps that cannot be indexed").  Used by the recorder
(:mod:`.topic_recorder`) and by the monitor for its displacement.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["INDEX_REFUSALS", "SampleSequence", "Verdict", "sample_index"]

#: How far the stamps may go before a sample is set aside (docs/RECORDING.md, "Stamps that cannot be indexed").
FREE_GAP = 16  # a sample at most this many periods ahead of the newest is indexed at once
CONFIRM = 8  # a bigger jump ahead, or time going back to near 0, needs this many samples in order
RESTART_NEAR_ZERO = FREE_GAP  # a new run starts at k <= this (the simulator restarts at k = 0)
MAX_JUMP_S = 600.0  # a jump ahead by more than 10 minutes of samples is never indexed
MAX_INDEX = 1 << 27  # the bitmap's bound: k < 2^27 (16 MiB per topic; 37 h at 1 kHz)
HELD_DUPLICATES = 64  # resends of a candidate's newest sample counted while it waits
#: the bitmap keeps the newest 2 x 2^20 samples at most (35 min at 1 kHz): an older half is dropped, its
#: holes final (a sample older than that is a replay), so the recorder's memory does not grow with the run
WINDOW_BYTES = 1 << 17
#: a run that holds fewer samples than this (newest - first) takes an earlier sample in front of it:
#: forged stamps a few tens of periods ahead can come before the simulator's first ones (a restart
#: this soon after a start is not a case: the simulator runs for longer than 64 ms)
YOUNG_RUN = 4 * FREE_GAP
#: a run's first samples, held until the graph says whose they are (the simulator's first moments, a
#: monitor joining a running loop, or an attacker's), are held at most this long; an undescribed
#: writer is foreign after 5 s (``PublisherWatch.unknown_grace_s``)
MAX_START_HOLD_S = 6.0
#: ... and, beside a foreign writer, taken only if its samples began to go on in order at most this long
#: (wall seconds) before the expected writer was described: the simulator's first samples come a few
#: milliseconds before its writer is on the graph, and the graph is polled every 0.5 s
START_GRACE_S = 1.5


@dataclass
class Verdict:
    """What :meth:`SampleSequence.add` made of a sample: ``released`` are the samples now indexed
    (``(k, duplicate, payload)``, in arrival order: a confirmed candidate's held samples, or this
    one), after a new run was started when ``new_run``; ``refused`` the reason when this sample
    was set aside; ``held`` when it waits for the samples after it to confirm it."""

    released: list = field(default_factory=list)
    new_run: bool = False
    refused: str | None = None
    held: bool = False


#: what :func:`sample_index` refuses: a stamp that is no sample of any run
INDEX_REFUSALS = frozenset({"negative_stamp", "off_grid", "beyond_index"})


def sample_index(stamp: int, period_ns: int) -> tuple[int | None, str | None]:
    """``(k, None)`` for a stamp on the control grid within the index, else ``(None, reason)``."""
    if stamp < 0:
        return None, "negative_stamp"
    k, rem = divmod(stamp, period_ns)
    if rem:
        return None, "off_grid"
    if k >= MAX_INDEX:
        return None, "beyond_index"
    return k, None


class _Candidate:
    """Samples held until ``CONFIRM`` of them in order show a new run (``restart``) or a jump ahead."""

    def __init__(self, kind: str, k: int, payload):
        self.kind, self.held, self.dups = kind, [(k, payload)], 0
        self.grew_at: float | None = None  # a start: when its samples first went on in order

    @property
    def last(self) -> int:
        return self.held[-1][0]


class SampleSequence:
    """Which samples k (stamps k·T) arrived on one topic; a bit per sample.

    A sample is indexed when it is the newest again (a resend: a duplicate), at most ``FREE_GAP``
    periods after the newest, or fills a hole of the current run (in front of it too, while the
    run spans fewer than ``YOUNG_RUN`` samples).  A jump further ahead (up to
    ``MAX_JUMP_S`` of samples), or time going back to near 0 (a restarted simulator counts again
    from k = 0), is held until ``CONFIRM`` samples in order (gaps of at most ``FREE_GAP``) follow
    it, and then indexed (the jump) or starts a new run (the restart); a sample that breaks the
    order first sets the held ones aside; while a foreign publisher is on the topic (``suspect``)
    no jump or restart is taken at all.  ``trust`` (a node's fresh view of the topic's publishers,
    a ``GraphView`` from ``TwinNode.topic_view``; None offline) is asked before a run's first
    sample is taken, so a stream sent before the simulator's never becomes the run: unless the
    expected publisher is described and the sample is near 0, the samples in order are held until
    the graph decides (:meth:`_settle`; :meth:`recheck` asks again without a sample); and
    before a jump or restart is held or confirmed (the graph between two polls).  An old sample
    seen before is a replay, set aside.
    Set-aside samples are counted by reason in ``unindexed`` and never change the bitmap, the run
    or the missing samples.  Missing samples are counted per run and summed."""

    def __init__(self, period_ns: int, clock: Callable[[], float] = time.monotonic):
        self.period_ns = period_ns
        self.clock = clock  # wall seconds, for START_GRACE_S
        self.max_jump = max(CONFIRM, int(MAX_JUMP_S * 1e9 // period_ns))
        self.bits = bytearray()
        self.base_byte = 0  # the bitmap's first byte holds samples 8 * base_byte ...
        self.unique = 0
        self.duplicates = 0
        self.unindexed: dict[str, int] = {}
        self.first_k: int | None = None  # of the current run
        self.last_k: int | None = None
        self.runs = 1
        self._earlier_unique = 0
        self._earlier_missing = 0
        self._cand: _Candidate | None = None
        #: a foreign publisher is on the topic: no jump or restart is taken (``<kind>_while_foreign``)
        self.suspect = False
        #: () -> GraphView: who is on the topic now (None: ask nobody)
        self.trust: Callable[[], object] | None = None
        self.max_start_hold = int(MAX_START_HOLD_S * 1e9 // period_ns)

    @property
    def off_grid(self) -> int:
        return self.unindexed.get("off_grid", 0)

    def refuse(self, reason: str, n: int = 1) -> None:
        self.unindexed[reason] = self.unindexed.get(reason, 0) + n

    def _seen(self, k: int) -> bool:
        """Indexed already; a sample older than the bitmap's window counts as seen (its hole is final)."""
        byte, bit = divmod(k, 8)
        byte -= self.base_byte
        return byte < 0 or (byte < len(self.bits) and bool(self.bits[byte] >> bit & 1))

    def add(self, stamp: int, payload=None) -> Verdict:
        k, reason = sample_index(stamp, self.period_ns)
        if reason is not None:
            self.refuse(reason)
            return Verdict(refused=reason)
        c = self._cand
        if c is not None and c.kind == "start":
            return self._start(stamp, k, payload)
        if c is not None and c.kind == "restart" and k > self.last_k:
            self._abandon()  # the current run goes on: no restart
        elif c is not None:
            if k == c.last:
                if c.dups < HELD_DUPLICATES:
                    c.dups += 1
                    return Verdict(held=True)
                self.refuse("replayed")
                return Verdict(refused="replayed")
            if c.last < k <= c.last + FREE_GAP:
                c.held.append((k, payload))
                return self._confirm() if len(c.held) >= CONFIRM else Verdict(held=True)
            self._abandon()
        last = self.last_k
        if last is None:
            view = self.trust() if self.trust is not None else None
            if view is not None and (k > FREE_GAP or not view.expected):
                if view.foreign and k > FREE_GAP:  # beside a foreign writer only a start at 0 can be the run
                    self.refuse("start_while_foreign")
                    return Verdict(refused="start_while_foreign")
                self._cand = _Candidate("start", k, payload)  # the graph decides (_settle)
                return Verdict(held=True)
            if k <= FREE_GAP:
                return Verdict(released=[self._index(k, payload)])
            return self._hold("jump", k, payload)
        if k == last:
            self.duplicates += 1
            return Verdict(released=[(k, True, payload)])
        if k > last + self.max_jump:
            self.refuse("far_ahead")
            return Verdict(refused="far_ahead")
        if k > last + FREE_GAP:
            return self._hold("jump", k, payload)
        if k > last or (k >= self.first_k and not self._seen(k)):
            return Verdict(released=[self._index(k, payload)])
        if k < self.first_k and last - self.first_k < YOUNG_RUN:
            # a run that young began before the first sample that came (e.g. messages stamped a
            # little ahead, sent before the simulator's first): an earlier sample fills in front
            return Verdict(released=[self._index(k, payload)])
        if k <= RESTART_NEAR_ZERO:
            return self._hold("restart", k, payload)
        self.refuse("replayed")
        return Verdict(refused="replayed")

    def _hold(self, kind: str, k: int, payload) -> Verdict:
        if self.suspect or self._foreign():  # samples in order that confirm it could all be the foreign one's
            self.refuse(f"{kind}_while_foreign")
            return Verdict(refused=f"{kind}_while_foreign")
        self._cand = _Candidate(kind, k, payload)
        return Verdict(held=True)

    def _abandon(self) -> None:
        c, self._cand = self._cand, None
        self.refuse(f"unconfirmed_{c.kind}", len(c.held) + c.dups)

    def _foreign(self) -> bool:
        return self.trust is not None and self.trust().foreign

    def _start(self, stamp: int, k: int, payload) -> Verdict:
        """A run's first samples, held while the graph describes no expected writer (:meth:`_settle`);
        while they are held, this one joins them in order, or is refused; once settled, on its own."""
        view = self.trust()
        out = self._settle(view)
        if out is None:
            c = self._cand
            if c.last < k <= c.last + FREE_GAP:
                c.held.append((k, payload))
                if c.grew_at is None:
                    c.grew_at = self.clock()
                return Verdict(held=True)
            if k == c.last and c.dups < HELD_DUPLICATES:
                c.dups += 1
                return Verdict(held=True)
            # out of the held ones' order: one of the two streams is not the run
            reason = "start_while_foreign" if view.foreign and k > FREE_GAP else "unconfirmed_start"
            self.refuse(reason)
            return Verdict(refused=reason)
        now = self.add(stamp, payload)
        out.released += now.released
        out.new_run, out.refused, out.held = now.new_run, now.refused, now.held
        return out

    def _settle(self, view, final: bool = False) -> Verdict | None:
        """The held start once the graph decides; None: still held.  Taken when an expected writer is
        described, if it begins at k <= ``FREE_GAP`` (the simulator starts at 0; beside a foreign writer
        only if its samples began to go on in order at most ``START_GRACE_S`` before: a stream from
        near 0 sent long before the simulator is not its run), or later, with nobody else on the
        graph, after ``CONFIRM`` samples in order (a monitor joining a running loop).  Refused beside a
        foreign writer when it begins past ``FREE_GAP``, or after ``MAX_START_HOLD_S``.  ``final`` (the
        recording ends first): taken unless a foreign writer is on."""
        c = self._cand
        beyond = c.held[0][0] > FREE_GAP
        if view.foreign and beyond:
            return self._drop_start("start_while_foreign")
        if view.expected and not beyond:
            if view.foreign and c.grew_at is not None and self.clock() - c.grew_at > START_GRACE_S:
                return self._drop_start("start_while_foreign")
            return self._take_start()
        if view.expected and not view.pending and len(c.held) >= CONFIRM:
            return self._take_start()
        if final:
            return self._drop_start("start_while_foreign") if view.foreign else self._take_start()
        if len(c.held) >= self.max_start_hold:
            return self._drop_start("unconfirmed_start")
        return None

    def _take_start(self) -> Verdict:
        c, self._cand = self._cand, None
        self.duplicates += c.dups
        return Verdict(released=[self._index(k, p) for k, p in c.held])

    def _drop_start(self, reason: str) -> Verdict:
        c, self._cand = self._cand, None
        self.refuse(reason, len(c.held) + c.dups)
        return Verdict()

    def recheck(self, final: bool = False) -> Verdict:
        """Ask the graph again about a held start (call it from a timer, and with ``final`` before the
        summary): the samples it releases, if any.  A short run can end before a next sample would."""
        if self._cand is None or self._cand.kind != "start" or self.trust is None:
            return Verdict()
        return self._settle(self.trust(), final) or Verdict(held=True)

    def _confirm(self) -> Verdict:
        c, self._cand = self._cand, None
        if self._foreign():  # it came while the graph was between two polls
            reason = f"{c.kind}_while_foreign"
            self.refuse(reason, len(c.held) + c.dups)
            return Verdict(refused=reason)
        out = Verdict(new_run=c.kind == "restart" and self.last_k is not None)
        if out.new_run:
            self._new_run()
        self.duplicates += c.dups  # resends while it waited (not handed out again)
        out.released = [self._index(k, p) for k, p in c.held]
        return out

    def _index(self, k: int, payload) -> tuple[int, bool, object]:
        byte, bit = divmod(k, 8)
        byte -= self.base_byte
        if byte >= 2 * WINDOW_BYTES:  # slide: the older part goes, with it the chance to fill its holes
            shift = (byte - WINDOW_BYTES) // WINDOW_BYTES * WINDOW_BYTES  # k lands in the window's newer half
            del self.bits[:shift]
            self.base_byte += shift
            byte -= shift
        if byte >= len(self.bits):
            grow = max(byte + 1 - len(self.bits), len(self.bits))
            self.bits.extend(bytes(min(grow, 2 * WINDOW_BYTES - len(self.bits))))
        self.bits[byte] |= 1 << bit
        self.unique += 1
        self.first_k = k if self.first_k is None else min(self.first_k, k)
        self.last_k = k if self.last_k is None else max(self.last_k, k)
        return k, False, payload

    def _new_run(self) -> None:
        self._earlier_unique += self.unique
        self._earlier_missing += self.missing_in_run
        self.runs += 1
        self.bits = bytearray()
        self.base_byte = 0
        self.unique = 0
        self.first_k = self.last_k = None

    @property
    def missing_in_run(self) -> int:
        """Samples 0..last_k of the current run that never arrived (a late start counts: the sim starts at 0)."""
        return 0 if self.last_k is None else self.last_k + 1 - self.unique

    @property
    def missing(self) -> int:
        """Missing samples over all runs."""
        return self._earlier_missing + self.missing_in_run

    def unindexed_counts(self) -> dict[str, int]:
        """Samples set aside, by reason; the ones a candidate still holds are ``pending``."""
        out = dict(self.unindexed)
        if self._cand is not None:
            out["pending"] = len(self._cand.held) + self._cand.dups
        return out

    def summary(self) -> dict:
        unindexed = self.unindexed_counts()
        return {"unique_samples": self._earlier_unique + self.unique, "first_k": self.first_k,
                "last_k": self.last_k, "missing": self.missing, "duplicates": self.duplicates,
                "off_grid": self.off_grid, "runs": self.runs, "unindexed": unindexed,
                "unindexed_total": sum(unindexed.values()), "index_bytes": len(self.bits)}
