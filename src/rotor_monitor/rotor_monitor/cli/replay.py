"""Republish a recorded bag with its original timing and /clock.

Publish every message of a rosbag2 bag (OUT/bag of a run) as it was recorded (serialized, not
decoded), message i at start + (log_time_i - log_time_0) / rate, one publisher per topic with
the twin's QoS (reliable, volatile).  /clock is republished when it is in the bag; a bag
without it gets a /clock made from the header stamps (the simulation time).  The replay waits
(--wait) until every replayed topic has a subscriber, so a monitor started just before sees
the bag from its first message (then half a second more, for the subscribers' other readers
to match too).  At the end it waits until every subscriber has acknowledged every message
(reliable delivery repairs a lost sample only while its publisher exists).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from rotor_sim.model.params import ParameterError
from rotor_sim.ros.topics import CLOCK, MONITOR_TOPICS, REPLAY_NODE

from rotor_monitor.cli.common import require_positive, require_range
from rotor_monitor.record.bag_recovery import read_messages, topic_types


def add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory")
    parser.add_argument("--rate", type=float, default=1.0, metavar="R", help="speed factor (default 1)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    parser.add_argument("--monitor-outputs", action="store_true",
                        help=f"also replay the monitor's own outputs ({', '.join(MONITOR_TOPICS)}; left out by "
                             "default, so a monitor listening to the replay does not mix its own with the recorded)")
    parser.add_argument("--loop", action="store_true", help="start over at the end, until interrupted")
    parser.add_argument("--wait", type=float, default=5.0, metavar="S",
                        help="wait up to S s for a subscriber on every topic before starting (default 5)")
    parser.add_argument("--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID to publish on")


def run(args: argparse.Namespace) -> int:
    if not (0 <= args.wait < float("inf")):
        raise ParameterError(f"--wait: expected >= 0 s, got {args.wait}")
    require_range("--domain-id", args.domain_id, 0, 232)
    replay(args.bag, args.rate, args.topics, args.loop, args.wait, args.domain_id,
           monitor_outputs=args.monitor_outputs)
    return 0


def _select(bag: Path, topics: list[str] | None, monitor_outputs: bool = False) -> dict[str, str]:
    """The topics to replay: ``topics`` (all in the bag), or every topic of the bag but the monitor's
    own outputs (unless ``monitor_outputs``)."""
    types = topic_types(bag)
    if not types:
        raise ParameterError(f"{bag}: the bag lists no topics")
    if topics:
        unknown = [t for t in topics if t not in types]
        if unknown:
            raise ParameterError(f"--topics: not in the bag: {', '.join(unknown)}; the bag has: {', '.join(types)}")
        return {t: types[t] for t in topics}
    return {t: ty for t, ty in types.items() if monitor_outputs or t not in MONITOR_TOPICS}


def _interrupt_on(*signals) -> dict:
    """SIGINT (and SIGTERM) end a replay cleanly, also when the process inherited SIGINT ignored (a
    background job of a shell, a CI runner): as the nodes do, the replay sets its handlers itself.
    Returns the handlers it replaced (restored when the replay ends)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, signal.default_int_handler) for sig in signals}


def replay(bag: str | Path, rate: float = 1.0, topics: list[str] | None = None, loop: bool = False,
           wait_s: float = 5.0, domain_id: int | None = None, qos_depth: int = 1000, quiet: bool = False,
           monitor_outputs: bool = False) -> dict:
    """Replay ``bag``; returns ``{"published": {topic: n}, "wall_s": s, "loops": n}``."""
    require_positive("--rate", rate, "a positive factor")
    bag = Path(bag)
    selected = _select(bag, topics, monitor_outputs)
    import rclpy
    from rclpy.context import Context
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from rotor_sim.ros.messages import stamp_from_ns
    from rotor_sim.ros.topics import msg_class

    from rotor_monitor.record.topic_recorder import stamp_ns

    old_handlers = _interrupt_on(signal.SIGINT, signal.SIGTERM)
    ctx = Context()
    kw = {"domain_id": domain_id} if domain_id is not None else {}
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO, **kw)
    node = rclpy.create_node(REPLAY_NODE, context=ctx)
    qos = QoSProfile(depth=qos_depth, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(msg_class(ty), t, qos) for t, ty in selected.items()}
    synth_clock = CLOCK not in topic_types(bag)
    clock_pub = node.create_publisher(Clock, CLOCK, qos) if synth_clock else None
    published = {t: 0 for t in selected}
    loops, t_start = 0, time.monotonic()
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
            time.sleep(0.05)
        if wait_s > 0:
            time.sleep(min(0.5, wait_s))  # a node's other readers (of the same topics) match a moment later
        alone = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
        if alone and not quiet:
            print(f"rotor-twin replay: warning: nothing subscribes to {', '.join(alone)} (after --wait {wait_s:g} s): "
                  "replaying anyway", file=sys.stderr)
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
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)
    out = {"published": published, "wall_s": time.monotonic() - t_start, "loops": loops}
    if not quiet:
        total = sum(published.values())
        print(f"rotor-twin replay: {total} messages on {len(published)} topics in {out['wall_s']:.2f} s "
              f"(rate {rate:g}, {loops} pass{'es' if loops != 1 else ''})")
        for t, n in published.items():
            print(f"  {t:28s} {n}")
    return out

