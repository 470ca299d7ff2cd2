"""A reader of someone else's on the twin's topics, run as a process of its own (tests/ros/test_frozen_reader.py).

    python -m support.listener [--topics T ...]

One rclpy node ``listener`` subscribes (reliable, keep-all, the topic table's types) to the topics
named (default: /rotor/displacement); it prints ``heard N`` on its first message and every 500th,
so a test knows it is matched and taking before it freezes it (SIGSTOP).
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rotor_sim.ros.topics import DISPLACEMENT, TOPICS, msg_class, qos_profile


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="listener", description=__doc__.split("\n\n")[0])
    ap.add_argument("--topics", nargs="+", default=[DISPLACEMENT], choices=sorted(TOPICS), metavar="TOPIC")
    args = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("listener")
    heard = [0]

    def on(_msg):
        heard[0] += 1
        if heard[0] % 500 == 1:
            print(f"heard {heard[0]}", flush=True)

    for t in args.topics:
        node.create_subscription(msg_class(TOPICS[t].type), t, on, qos_profile(1000, "keep_all"))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
