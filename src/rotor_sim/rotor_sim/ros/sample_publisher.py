"""What the simulator puts on the topics for one sample, and when.

Displacement and velocity (what a controller reads) go out first and alone; ``/clock``, the shaft,
the contact force and, with an absorber, its displacement relative to the disc (the *aux*
messages, on no loop's path) follow: at once in lockstep, where the controller computes
meanwhile, and in real time once the answer to the sample arrived (:meth:`SamplePublisher.flush`,
called by the node), or at the next tick at the latest.  A sample's aux messages always go out
before any message of the next one.  The five state messages are serialized in place
(:class:`~rotor_sim.ros.messages.SampleCdr`): ``Publisher.publish`` takes the bytes as they are.
"""

from __future__ import annotations

from rotor_sim.ros.messages import SampleCdr, absorber_msg, stamp_from_ns
from rotor_sim.ros.topics import ABSORBER, CLOCK, CONTACT, DISPLACEMENT, SHAFT, VELOCITY


class SamplePublisher:
    """Publishes sample k of an engine (:class:`~rotor_sim.engine.sim_engine.SimEngine`) on the node's
    publishers ``pubs`` (``{topic: Publisher}``; :data:`ABSORBER` only when the rig has an absorber)."""

    def __init__(self, pubs: dict, lockstep: bool):
        self.loop = tuple((pubs[t], t) for t in (DISPLACEMENT, VELOCITY))
        self.aux = tuple((pubs[t], t) for t in (CLOCK, SHAFT, CONTACT, ABSORBER) if t in pubs)
        self.absorber = ABSORBER in pubs
        self.lockstep = lockstep
        self.cdr = SampleCdr()
        self.pending: dict | None = None  # real time: the newest sample's aux messages, not sent yet

    def publish(self, engine, k_ns: int) -> None:
        """Sample ``k_ns`` (its stamp, ns): the state of ``engine`` now."""
        self.flush()  # the previous sample's, if its answer never came
        e = engine
        fx, fy = e.contact()
        msgs = self.cdr.fill(k_ns, *e.state, e.shaft.phase, e.shaft.omega, fx, fy)
        if self.absorber:
            a = e.absorber_state
            msgs[ABSORBER] = absorber_msg(stamp_from_ns(k_ns), a[0] - e.state[0], a[1] - e.state[1])
        for pub, topic in self.loop:
            pub.publish(msgs[topic])
        self.pending = msgs
        if self.lockstep:
            self.flush()

    def flush(self) -> None:
        """Send the pending sample's aux messages (nothing when none is pending)."""
        msgs, self.pending = self.pending, None
        if msgs is not None:
            for pub, topic in self.aux:
                pub.publish(msgs[topic])
