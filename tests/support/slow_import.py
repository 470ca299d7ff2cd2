"""A module whose import takes ``SLOW_IMPORT_S`` seconds (env, default 1.5), then, run as a program,
prints ``main ARGV`` (tests/unit/test_node_launch.py): a node's heavy imports, in small."""

import os
import sys
import time

print("importing", flush=True)
time.sleep(float(os.environ.get("SLOW_IMPORT_S", "1.5")))

if __name__ == "__main__":
    print("main " + " ".join(sys.argv[1:]), flush=True)
