"""A node module in small (tests/unit/test_node_launch.py): its import takes ``SLOW_IMPORT_S`` seconds
(env, default 1.5); run as a program it prints ``main ARGV``, then, as a node's ``main`` does, calls
``run_node``, which ends it (128 + the signal) when a stop signal came during the import; without
one it exits 0 before ``run_node`` would start ROS."""

import os
import sys
import time

print("importing", flush=True)
time.sleep(float(os.environ.get("SLOW_IMPORT_S", "1.5")))

if __name__ == "__main__":
    print("main " + " ".join(sys.argv[1:]), flush=True)
    from rotor_sim.ros import node_launch

    if node_launch.HELD:
        from rotor_sim.ros.node_main import run_node

        sys.exit(run_node(None, "slow_import", "", sys.argv))
