"""The health of a node's input stream, logged and on /diagnostics (around
:mod:`.stale_watch`, shared by ``controller_node`` and ``monitor_node``).

One status, ``<node>: input``: ERROR once when the stream goes stale (repeated by the node's
summary while it lasts), OK once when it recovers; a silence after the run's last sample (the
node's ``run_end_s``, when known) is the run's end: OK, logged once.  Simulated time going backwards (a restarted
simulator starts again at sample 0) calls the node's ``on_new_run`` and is logged; a silence
alone is not a new run (a lockstep resend, a replayed pause).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rotor_sim.ros.messages import diagnostic
from rotor_sim.ros.stale_watch import SampleClock, StaleWatch


class InputHealth:
    def __init__(self, node, pub_diag, stale_after_s: float, topics: Callable[[], str],
                 on_new_run: Callable[[], str], extra_values: Callable[[], dict] = dict):
        """``topics()`` names the watched topics; ``on_new_run()`` drops the node's per-run state
        and says what it dropped; ``extra_values()`` adds to the status's values."""
        self.node = node
        self.pub_diag = pub_diag
        self.watch = StaleWatch(stale_after_s)
        self.clock = SampleClock()  # displacement stamps: an older one is a restarted simulator
        self.topics = topics
        self.on_new_run = on_new_run
        self.extra_values = extra_values
        self.name = node.get_name()

    @property
    def state(self) -> str:
        return self.watch.state

    def sample(self, k: int | None = None) -> None:
        """An input sample arrived (``k``: its displacement stamp, when it has one)."""
        now = time.monotonic()
        age = self.watch.age(now)
        if self.watch.seen(now) == "recovered":
            text = f"recovered: {self.topics()} again after {age:.2f} s"
            self.node.get_logger().info(f"input {text}")
            self.publish("OK", text, age)
        newest = self.clock.newest_ns
        if k is not None and self.clock.update(k):
            dropped = self.on_new_run()
            self.node.get_logger().info(f"simulated time went back from {newest * 1e-9:.4f} s to "
                                        f"{k * 1e-9:.4f} s (a new simulator run): {dropped}")

    def ended(self) -> bool:
        """Has the run's last sample come (the node's ``run_end_s``, when it knows it)?"""
        end_s = float(self.node.opt.get("run_end_s", 0.0))
        return end_s > 0 and self.node.sim_time_ns() >= round(end_s * 1e9) - 1

    def check(self) -> None:
        """Call periodically: reports the stream going stale, once (at the run's end: that it ended)."""
        if self.watch.check(time.monotonic()) == "stale":
            if self.ended():
                text = f"input ended: the run's last sample (t = {self.node.sim_time_ns() * 1e-9:.4f} s) came"
                self.node.get_logger().info(text)
                self.publish("OK", text, self.watch.age(time.monotonic()))
                return
            self.node.get_logger().error(self.stale_text())
            self.repeat()

    def repeat(self) -> None:
        """While the stream is stale, say so again (the node's once-a-second summary calls this)."""
        if self.watch.state == "stale" and not self.ended():
            self.publish("ERROR", self.stale_text(), self.watch.age(time.monotonic()))

    def stale_text(self) -> str:
        return f"stale input: no sample on {self.topics()} for more than {self.watch.stale_after_s:g} s"

    def publish(self, level: str, text: str, age) -> None:
        values = {"state": self.watch.state, "age_s": age if age is not None else "none",
                  "stale_after_s": self.watch.stale_after_s, "stale_count": self.watch.stale_count,
                  **self.extra_values()}
        self.pub_diag.publish(diagnostic(self.node.sim_stamp(), f"{self.name}: input", self.name,
                                         level, text, values))
