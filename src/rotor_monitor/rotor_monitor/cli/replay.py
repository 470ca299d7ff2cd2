"""``rotor-twin replay BAG``: republish a recorded bag with its original timing (and /clock).

An in-process rclpy publisher: one publisher per topic with the QoS the twin uses (reliable,
volatile), the serialized messages published as they were recorded (no decoding), message i
sent at ``start + (log_time_i - log_time_0) / rate``.  /clock is republished when it is in the
bag; a bag without it gets a /clock made from the header stamps (the simulation time).  The
replay waits (``wait_s``) until every replayed topic has a subscriber, so a monitor started
just before it sees the bag from its first message (then it waits half a second more, for the
subscribers' other readers to match too).  At the end it waits until every subscriber has
acknowledged every message (reliable delivery repairs a lost sample only while its publisher
exists).
"""

from __future__ import annotations

import time
from pathlib import Path

from rotor_sim.model.params import ParameterError

from rotor_monitor.record.bag_recovery import BagReadError, read_messages, topic_types


def _select(bag: Path, topics: list[str] | None) -> dict[str, str]:
    types = topic_types(bag)
    if not types:
        raise ParameterError(f"{bag}: the bag lists no topics")
    if topics:
        unknown = [t for t in topics if t not in types]
        if unknown:
            raise ParameterError(f"--topics: not in the bag: {', '.join(unknown)}; the bag has: {', '.join(types)}")
        return {t: types[t] for t in topics}
    return types


def replay(bag: str | Path, rate: float = 1.0, topics: list[str] | None = None, loop: bool = False,
           wait_s: float = 5.0, domain_id: int | None = None, qos_depth: int = 1000, quiet: bool = False) -> dict:
    """Replay ``bag``; returns ``{"published": {topic: n}, "wall_s": s, "loops": n}``."""
    if not (rate > 0):
        raise ParameterError(f"--rate: expected a positive factor, got {rate}")
    bag = Path(bag)
    selected = _select(bag, topics)
    import rclpy
    from rclpy.context import Context
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from rotor_sim.ros.messages import stamp_from_ns

    from rotor_monitor.record.topic_recorder import stamp_ns
    from rotor_monitor.ros_tap import message_class

    ctx = Context()
    kw = {"domain_id": domain_id} if domain_id is not None else {}
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO, **kw)
    node = rclpy.create_node("rotor_twin_replay", context=ctx)
    qos = QoSProfile(depth=qos_depth, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(message_class(ty), t, qos) for t, ty in selected.items()}
    synth_clock = "/clock" not in topic_types(bag)
    clock_pub = node.create_publisher(Clock, "/clock", qos) if synth_clock else None
    published = {t: 0 for t in selected}
    loops, t_start = 0, time.monotonic()
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
            time.sleep(0.05)
        if wait_s > 0:
            time.sleep(min(0.5, wait_s))  # a node's other readers (of the same topics) match a moment later
        t_start = time.monotonic()
        while True:
            loops += 1
            t0_log = None
            w0 = time.monotonic()
            last_clock = -1
            for m in read_messages(bag, selected):
                if t0_log is None:
                    t0_log = m.log_time_ns
                due = w0 + (m.log_time_ns - t0_log) * 1e-9 / rate
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                if clock_pub is not None:
                    try:
                        st = stamp_ns(m.data)
                    except ValueError:
                        st = -1
                    if st > last_clock and m.publish_time_ns == st:
                        last_clock = st
                        clock_pub.publish(Clock(clock=stamp_from_ns(st)))
                pubs[m.topic].publish(m.data)
                published[m.topic] += 1
            if not loop:
                break
    except KeyboardInterrupt:
        pass
    finally:
        # a reliable sample lost on the way is repaired by the publisher only while it exists: wait until
        # every subscriber acknowledged everything before the publishers go
        from rclpy.duration import Duration

        for pub in [*pubs.values(), *([clock_pub] if clock_pub is not None else [])]:
            pub.wait_for_all_acked(Duration(seconds=5.0))
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    out = {"published": published, "wall_s": time.monotonic() - t_start, "loops": loops}
    if not quiet:
        total = sum(published.values())
        print(f"rotor-twin replay: {total} messages on {len(published)} topics in {out['wall_s']:.2f} s "
              f"(rate {rate:g}, {loops} pass{'es' if loops != 1 else ''})")
        for t, n in published.items():
            print(f"  {t:28s} {n}")
    return out


def run(bag: str, rate: float, topics: list[str] | None, loop: bool, wait_s: float,
        domain_id: int | None) -> int:
    try:
        replay(bag, rate, topics, loop, wait_s, domain_id)
    except BagReadError as exc:
        raise ParameterError(str(exc)) from None
    return 0
