"""A hostile publisher, run as a process of its own beside the twin (tests/ros/test_hostile_publisher.py).

    python -m support.attacker ATTACK [ATTACK ...] [--rate HZ] [--duration S] [--after-samples K] [--name NODE]

One rclpy node (``--name``, default ``attacker``) on the environment's ROS domain publishes, on
the twin's own topics with the topic table's types and QoS, the messages of the attacks named
(:data:`ATTACKS`): ``--rate`` rounds per second (0: as fast as it can: a flood), each round one
message of every attack.  It follows the run on /rotor/displacement, so an attack can aim at the
sample now in flight (``k``, the newest displacement seen); the attacks of :data:`ON_SAMPLE`
answer each displacement as it arrives instead, racing the real controller.  With
``--after-samples K`` its publishers appear only once it has seen sample K (an attacker that
joins a running loop).  It prints
``{"published": {topic: count}, "rounds": n, "seconds": s}`` on exit.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import SingleThreadedExecutor
from rotor_sim.model.params import TwinParams
from rotor_sim.ros.messages import POLE_NAMES, currents_msg, ns_from_stamp, stamp_from_ns, state_msgs
from rotor_sim.ros.topics import (
    CLOCK,
    COIL_CURRENTS,
    CONTACT,
    DISPLACEMENT,
    SHAFT,
    TOPICS,
    VELOCITY,
    msg_class,
    period_ns,
    qos_profile,
)
from sensor_msgs.msg import JointState

P = TwinParams()
T_NS = period_ns(P.controller.rate_hz)
C0 = P.amb.air_gap_m
FAR = 10**6  # periods ahead
MAX_SEC = 2**31 - 1
GOOD = [1.0, 1.0, 1.0, 1.0]  # within every bound


def at(sec: int, nanosec: int = 0) -> Time:
    return Time(sec=sec, nanosec=nanosec)


def samples(stamp, x=0.0, y=0.0, vx=0.0, vy=0.0) -> dict:
    """Every per-sample topic of the simulator, stamped ``stamp`` (a sample of the simulator's shape)."""
    return state_msgs(stamp, x, y, vx, vy, 0.0, P.rotor.spin_speed_rad_s, 0.0, 0.0)


def currents(stamp, values) -> JointState:
    msg = currents_msg(stamp, [0.0] * 4)
    msg.effort = [float(v) for v in values]
    msg.name = list(POLE_NAMES[:len(values)]) if len(values) <= 4 else list(POLE_NAMES) + ["extra"] * 4
    return msg


def wrong_names(stamp) -> JointState:
    msg = currents_msg(stamp, GOOD)
    msg.name = ["a", "b", "c", "d"]
    return msg


#: attack -> (k, the newest sample seen) -> [(topic, message)]; what each one is refused for is in
#: the test's table
ATTACKS = {
    "negative_stamp": lambda k: [(COIL_CURRENTS, currents_msg(at(-1), GOOD)),
                                 *((t, m) for t, m in samples(at(-1)).items() if t != CLOCK)],
    "max_stamp": lambda k: [(COIL_CURRENTS, currents_msg(at(MAX_SEC), GOOD)),
                            *samples(at(MAX_SEC)).items()],
    "far_future": lambda k: [(COIL_CURRENTS, currents_msg(stamp_from_ns((k + FAR) * T_NS), GOOD))],
    "absurd_current": lambda k: [(COIL_CURRENTS, currents_msg(stamp_from_ns(k * T_NS), [1e30, 1.0, 1.0, 1.0]))],
    "off_grid": lambda k: [(COIL_CURRENTS, currents_msg(stamp_from_ns(k * T_NS + 1), GOOD)),
                           (DISPLACEMENT, samples(stamp_from_ns(k * T_NS + 1))[DISPLACEMENT])],
    "non_finite": lambda k: [(COIL_CURRENTS, currents(stamp_from_ns(k * T_NS), [math.nan, 1.0, 1.0, 1.0])),
                             (DISPLACEMENT, samples(stamp_from_ns((k + 1) * T_NS), x=math.nan)[DISPLACEMENT]),
                             (VELOCITY, samples(stamp_from_ns((k + 1) * T_NS), vx=math.inf)[VELOCITY])],
    "wrong_shape": lambda k: [(COIL_CURRENTS, currents(stamp_from_ns(k * T_NS), [1.0, 1.0, 1.0])),
                              (COIL_CURRENTS, currents(stamp_from_ns(k * T_NS), [1.0] * 8)),
                              (COIL_CURRENTS, wrong_names(stamp_from_ns(k * T_NS))),
                              (SHAFT, JointState(header=samples(stamp_from_ns(k * T_NS))[SHAFT].header))],
    # far ahead of what the attacker saw, so more than one ahead of the controller's newest however far
    # the attacker's view lags (a lockstep loop outruns it; one ahead is velocity_next: in the window)
    "velocity_ahead": lambda k: [(VELOCITY, samples(stamp_from_ns((k + FAR) * T_NS), vx=0.01)[VELOCITY])],
    "displacement_far": lambda k: [(DISPLACEMENT, samples(stamp_from_ns((k + 1) * T_NS), x=1e3)[DISPLACEMENT])],
    # well-formed and within every window: the sample in flight again, far off (a spoofed duplicate)
    "duplicate_samples": lambda k: [(DISPLACEMENT, samples(stamp_from_ns(k * T_NS), x=5 * C0)[DISPLACEMENT])],
    "contact_spoof": lambda k: [(CONTACT, samples(stamp_from_ns(k * T_NS))[CONTACT])],
}
#: attacks sent as each displacement arrives, before the real controller answers it
ON_SAMPLE = {
    # well-formed currents for the sample, at once: all four poles at 5 A (no centring force)
    "answer_first": lambda k: [(COIL_CURRENTS, currents_msg(stamp_from_ns(k * T_NS), [5.0] * 4))],
    # the velocity of the next sample before the simulator sends it, in bounds (a forged pair)
    "velocity_next": lambda k: [(VELOCITY, samples(stamp_from_ns((k + 1) * T_NS), vx=0.05)[VELOCITY])],
}
#: the attacks that send only what the gates refuse (malformed or out of the window): the flood's
FLOOD = ("negative_stamp", "max_stamp", "far_future", "absurd_current", "off_grid", "non_finite", "wrong_shape",
         "velocity_ahead", "displacement_far")
TOPICS_USED = (CLOCK, COIL_CURRENTS, CONTACT, DISPLACEMENT, SHAFT, VELOCITY)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m support.attacker", description=__doc__.split("\n\n")[0])
    ap.add_argument("attacks", nargs="+", choices=sorted([*ATTACKS, *ON_SAMPLE, "flood"]), metavar="ATTACK",
                    help=f"one or more of {', '.join(sorted([*ATTACKS, *ON_SAMPLE]))}, or flood ({', '.join(FLOOD)})")
    ap.add_argument("--rate", type=float, default=200.0, help="rounds per second; 0 = as fast as possible")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to attack (wall)")
    ap.add_argument("--after-samples", type=int, default=-1, metavar="K",
                    help="create the publishers once sample K has been seen (default: at once)")
    ap.add_argument("--name", default="attacker", help="the node's name")
    args = ap.parse_args(argv)
    names = [a for n in args.attacks for a in (FLOOD if n == "flood" else (n,))]
    periodic = [ATTACKS[n] for n in names if n in ATTACKS]
    racing = [ON_SAMPLE[n] for n in names if n in ON_SAMPLE]

    rclpy.init()
    node = rclpy.create_node(args.name)
    pubs: dict = {}

    def create_publishers():
        pubs.update({t: node.create_publisher(msg_class(TOPICS[t].type), t, qos_profile(1000)) for t in TOPICS_USED})

    if args.after_samples < 0:
        create_publishers()
    published = dict.fromkeys(TOPICS_USED, 0)
    newest = [-1]
    seen = [0]  # displacements taken

    def drain(ex, most: int = 10_000) -> None:
        """Take every displacement already queued, so ``newest`` is the newest sample, not one a round."""
        for _ in range(most):
            before = seen[0]
            ex.spin_once(timeout_sec=0.0)
            if seen[0] == before:
                return

    def send(batch):
        if not pubs:
            return
        for topic, msg in batch:
            pubs[topic].publish(msg)
            published[topic] += 1

    def on_sample(msg):
        seen[0] += 1
        ns = ns_from_stamp(msg.header.stamp)
        if ns >= 0 and ns % T_NS == 0 and ns // T_NS > newest[0]:
            newest[0] = ns // T_NS
            if not pubs and newest[0] >= args.after_samples:
                create_publishers()
            for attack in racing:
                send(attack(newest[0]))

    node.create_subscription(msg_class(TOPICS[DISPLACEMENT].type), DISPLACEMENT, on_sample, qos_profile(1000))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t0 = time.monotonic()
    rounds = 0
    pause = 1.0 / args.rate if args.rate > 0 else 0.0
    try:
        while time.monotonic() - t0 < args.duration:
            ex.spin_once(timeout_sec=pause if racing else 0.0)
            drain(ex)
            if periodic and pubs:
                for attack in periodic:
                    send(attack(max(newest[0], 0)))
                rounds += 1
                if pause and not racing:
                    time.sleep(pause)
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({"published": {t: n for t, n in published.items() if n}, "rounds": rounds,
                          "seconds": time.monotonic() - t0}), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
