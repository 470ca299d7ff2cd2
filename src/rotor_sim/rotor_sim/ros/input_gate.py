"""The input gates of the nodes: which well-formed but wrong messages are refused, and why.

A node passes every message it reads through the gate of its topic before the message may
change anything.  A gate answers None (accept) or a short reason code, and counts the refusals
by reason in :attr:`InputGate.refused` ({reason: count}, on /diagnostics and in the simulator's
stats file).  A refused message changes no state of the node (docs/TOPICS.md, "Input
validation").  The gates refuse only what no clean run sends, so a deterministic lockstep run
stays bit for bit the offline ``simulate_sampled``.

Reasons (:data:`REASONS`):

* ``length``, ``names``, ``non_finite``: the form of the message (``messages.currents_from_msg``
  raises :class:`Refused` with one of these; the sample gates check ``non_finite``).
* ``invalid_stamp``: ``nanosec`` ≥ 1e9, not a time (``messages.stamp_is_time``; the recorder says
  ``unparsable``).
* ``negative_stamp``, ``off_grid``: every stamp is ``k·T`` with k ≥ 0 (``stamp_ns % T_ns == 0``).
* ``ahead``: /amb/coil_currents: the answer is to a sample the simulator has not published yet;
  /rotor/velocity: stamped more than one period after the newest displacement (the simulator
  publishes a sample's displacement before its velocity; one period of slack for the two topics
  arriving out of order).  A forged future stamp can thus neither move the simulator's answer
  book nor wait in the controller to pair with the real displacement when it comes.
* ``too_old``: real time: an answer more than ``max_answer_age_periods`` older than the current
  sample (the simulator's *stale answers*: lateness, not hostility; not in ``dropped_messages``).
* ``current_range``: a pole current outside ±``current_limit_a`` (not [0, limit]: the controller
  publishes the unclamped law, whose pole currents go below 0 A in clean runs; the plant clamps
  when ``amb.saturate``).
* ``displacement_range``, ``velocity_range``: see :func:`displacement_bound_m` and
  :func:`velocity_bound_m_s`.
* ``foreign_publisher``: ``input_policy: strict`` (the simulator on /amb/coil_currents, the
  controller on the samples): a message that arrived while a publisher other than the expected
  ones was on its topic (:mod:`.publisher_watch`).
* ``pending_publisher``: ``input_policy: strict``: a message that arrived while its topic had a
  publisher the graph does not describe yet (a new writer's first messages; for a moment at the
  start, the expected one's too): not a foreign publisher by itself (the run stays ok for it).
"""

from __future__ import annotations

import math

REASONS = ("length", "names", "non_finite", "invalid_stamp", "negative_stamp", "off_grid", "ahead", "too_old",
           "current_range", "displacement_range", "velocity_range", "foreign_publisher", "pending_publisher")
#: refusals that are the loop's own lateness, not a wrong message (not counted as dropped)
BENIGN = frozenset({"too_old"})

#: Displacement bound, in air gaps.  The simulator stops integrating, and publishing, once
#: r > ``unbounded_rho`` · c0 (10 by default), so no real sample lies beyond 10 c0; 20 leaves a
#: factor of 2 (a simulator run with ``unbounded_rho`` up to 20).  The stator is at 1 c0: a
#: sample at 20 c0 is already twenty gaps deep into it.
DISPLACEMENT_GAPS = 20.0


class Refused(ValueError):
    """A message refused for ``reason`` (one of :data:`REASONS`); ``str()`` says what is wrong."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason


def displacement_bound_m(p) -> float:
    """The largest accepted r = √(x² + y²) (m): :data:`DISPLACEMENT_GAPS` air gaps."""
    return DISPLACEMENT_GAPS * p.amb.air_gap_m


def velocity_bound_m_s(p) -> float:
    """The largest accepted speed √(ẋ² + ẏ²) (m/s): R (ω_fast + Ω) with R the displacement bound.

    A motion inside radius R moves at most at R times its fastest frequency.  The fastest free
    motion is the rotor bouncing on the stator: ω_fast = √(k_max / m) with k_max the stiffest
    the rotor sees at radius R, the shaft's k + Δk hardened by its cubic term 3 (k_n + Δk_n) R²,
    plus the contact stiffness k_r; the forced whirl adds the spin Ω.  On the default rig
    ω_fast = 3,380 rad/s and the bound is 38 m/s (76,000 c0/s) at 410 rad/s.  The fastest real
    sample of any preset, the runaway of ``pd_weak_quasi`` just before it is declared unbounded
    (r = 7.4 c0), is 9.4 m/s, a fifth of its bound; a steady rub orbit (``off``) 0.31 m/s
    (tests/unit/test_input_gate.py).  A forced whirl at R/2 = 10 c0 stays inside up to
    Ω = 2 (ω_fast + Ω₀), 7,600 rad/s on the default rig, so a live change of the simulator's spin
    speed, which the controller does not follow, does not make its samples refused.
    """
    r, c = p.rotor, p.contact
    radius = displacement_bound_m(p)
    k_max = (r.stiffness_n_per_m + r.stiffness_asymmetry_n_per_m
             + 3.0 * (r.cubic_stiffness_n_per_m3 + r.cubic_stiffness_asymmetry_n_per_m3) * radius ** 2
             + c.stiffness_n_per_m)
    return radius * (math.sqrt(k_max / r.mass_kg) + r.spin_speed_rad_s)


class InputGate:
    """The refusal count of one node's input, and the stamp rule every topic shares."""

    def __init__(self, period_ns: int):
        if int(period_ns) != period_ns or period_ns < 1:
            raise ValueError(f"period_ns: expected a whole number of ns >= 1, got {period_ns!r}")
        self.period_ns = int(period_ns)
        self.refused: dict[str, int] = {}
        self.detail = ""  # what was wrong with the last message refused, for the log

    def count(self, reason: str, detail: str = "") -> str:
        """Count a refusal (e.g. of the form, from :class:`Refused`) and return its reason."""
        if reason not in REASONS:
            raise KeyError(f"{reason!r}: not one of {', '.join(REASONS)}")
        self.refused[reason] = self.refused.get(reason, 0) + 1
        self.detail = detail or reason
        return reason

    def dropped(self) -> int:
        """Messages refused as wrong (every reason but the loop's own lateness, :data:`BENIGN`)."""
        return sum(n for r, n in self.refused.items() if r not in BENIGN)

    def stamp(self, stamp_ns: int) -> str | None:
        """The shared rule: stamps are k·T with k ≥ 0; counts and returns the reason, or None."""
        if stamp_ns < 0:
            return self.count("negative_stamp", f"stamp {stamp_ns} ns is negative")
        if stamp_ns % self.period_ns:
            return self.count("off_grid", f"stamp {stamp_ns} ns is not a multiple of the period "
                                          f"{self.period_ns} ns")
        return None


class CurrentsGate(InputGate):
    """The simulator's gate on /amb/coil_currents (after the form check of ``currents_from_msg``)."""

    def __init__(self, period_ns: int, current_limit_a: float):
        super().__init__(period_ns)
        if not (math.isfinite(current_limit_a) and current_limit_a > 0):
            raise ValueError(f"current_limit_a: expected a finite current > 0 A, got {current_limit_a!r}")
        self.current_limit_a = float(current_limit_a)
        self.newest_sent = -1  # the newest sample the simulator has published (-1: none yet)

    def published(self, k: int) -> None:
        """The simulator published sample k."""
        if k > self.newest_sent:
            self.newest_sent = int(k)

    def check(self, stamp_ns: int, currents, current_k: int = 0, max_age_periods: int | None = None) -> str | None:
        """None to accept the answer stamped ``stamp_ns``, else the reason (counted).

        ``max_age_periods``: real time, once the clock runs: refuse an answer to a sample more
        than this many periods before ``current_k`` (``too_old``); None: no age rule (lockstep,
        where an old answer is a normal duplicate after a resend and is ignored by the caller).
        """
        lim = self.current_limit_a
        if not all(math.isfinite(c) for c in currents):
            return self.count("non_finite", f"currents must be finite, got {list(currents)}")
        if not all(abs(c) <= lim for c in currents):
            return self.count("current_range", f"pole currents {list(currents)} A beyond ±{lim:g} A")
        reason = self.stamp(stamp_ns)
        if reason:
            return reason
        k = stamp_ns // self.period_ns
        if k > self.newest_sent:
            return self.count("ahead", f"answers sample {k}, the newest published is {self.newest_sent}")
        if max_age_periods is not None and current_k - k > max_age_periods:
            return self.count("too_old", f"answers sample {k}, {current_k - k} periods old")
        return None


class SampleGate(InputGate):
    """The controller's gate on /rotor/displacement and /rotor/velocity."""

    def __init__(self, period_ns: int, max_displacement_m: float, max_velocity_m_s: float):
        super().__init__(period_ns)
        self.max_displacement_m = float(max_displacement_m)
        self.max_velocity_m_s = float(max_velocity_m_s)
        #: stamp of the last displacement accepted; a stamp going back (a restarted simulator)
        #: replaces it, as the controller's new-run rule does.  None: none yet
        self.newest_displacement_ns: int | None = None

    @classmethod
    def for_params(cls, p, period_ns: int) -> SampleGate:
        return cls(period_ns, displacement_bound_m(p), velocity_bound_m_s(p))

    def displacement(self, stamp_ns: int, x: float, y: float) -> str | None:
        if not (math.isfinite(x) and math.isfinite(y)):
            return self.count("non_finite", f"non-finite x={x}, y={y}")
        r = math.hypot(x, y)
        if r > self.max_displacement_m:
            return self.count("displacement_range", f"r = {r:.6g} m beyond {self.max_displacement_m:.6g} m "
                                                    f"({DISPLACEMENT_GAPS:g} air gaps)")
        reason = self.stamp(stamp_ns)
        if reason:
            return reason
        self.newest_displacement_ns = int(stamp_ns)
        return None

    def velocity(self, stamp_ns: int, vx: float, vy: float) -> str | None:
        if not (math.isfinite(vx) and math.isfinite(vy)):
            return self.count("non_finite", f"non-finite vx={vx}, vy={vy}")
        v = math.hypot(vx, vy)
        if v > self.max_velocity_m_s:
            return self.count("velocity_range", f"speed {v:.6g} m/s beyond {self.max_velocity_m_s:.6g} m/s")
        reason = self.stamp(stamp_ns)
        if reason:
            return reason
        # before any displacement the reference is sample 0: a run starts there (a controller
        # started mid-run loses the one velocity that may come before its first displacement)
        ref = self.newest_displacement_ns or 0
        if stamp_ns > ref + self.period_ns:
            return self.count("ahead", f"stamp {stamp_ns} ns is more than one period after the newest "
                                       f"displacement ({ref} ns)")
        return None
