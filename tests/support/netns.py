"""A throw-away LAN of network namespaces on this machine, for tests that need separate hosts.

:class:`Lan` creates one namespace per host, each with its loopback and one veth link ``eth0``
into a bridge that lives in a namespace of its own (so nothing is added to the machine's own
network), with an address on one private subnet and a default route over the link (multicast
discovery needs a route).  Every name carries the process id and a counter, so parallel runs
never collide; :meth:`Lan.close` deletes every namespace (and with them every link) and is
safe to call twice or after a failed set-up.  Needs root and ``ip`` from iproute2.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import time

_counter = itertools.count()
SUBNET = "10.213.0"  # /24, private; each LAN is its own set of namespaces, so every run may use it


def unavailable() -> str | None:
    """Why namespaces cannot be used here (``None`` when they can)."""
    if shutil.which("ip") is None or shutil.which("bridge") is None:
        return "ip and bridge (iproute2) are not installed"
    if os.geteuid() != 0:
        return "creating network namespaces needs root (CI runs the tests as root)"
    probe = f"rtprobe{os.getpid()}x{next(_counter)}"
    res = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if res.returncode != 0:
        return f"ip netns add failed: {res.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str, ns: str | None = None) -> None:
    argv = ["ip", *(("-n", ns) if ns else ()), *args]
    res = subprocess.run(argv, capture_output=True, text=True, timeout=30)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: {res.stderr.strip()}")


class Lan:
    """Hosts ``names`` (e.g. ``["sim", "controller", "monitor"]``) on one bridged subnet."""

    def __init__(self, names: list[str]):
        tag = f"rt{os.getpid()}x{next(_counter)}"
        self.bridge_ns = f"{tag}-switch"
        self.ns = {n: f"{tag}-{n}" for n in names}
        self.addr = {n: f"{SUBNET}.{i + 1}" for i, n in enumerate(names)}
        self.port = {n: f"p{i}" for i, n in enumerate(names)}  # the bridge's end of each host's link
        self._made: list[str] = []
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        for ns in (self.bridge_ns, *self.ns.values()):
            _ip("netns", "add", ns)
            self._made.append(ns)
        br = self.bridge_ns
        _ip("link", "set", "lo", "up", ns=br)
        # no IGMP snooping: the bridge floods multicast (DDS discovery) to every port
        _ip("link", "add", "br0", "type", "bridge", "mcast_snooping", "0", ns=br)
        _ip("link", "set", "br0", "up", ns=br)
        for name, ns in self.ns.items():
            port = self.port[name]
            # both ends are created inside their namespaces: no name is ever taken in the root namespace
            _ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port, "netns", br)
            _ip("link", "set", port, "master", "br0", ns=br)
            _ip("link", "set", port, "up", ns=br)
            _ip("link", "set", "lo", "up", ns=ns)
            _ip("addr", "add", f"{self.addr[name]}/24", "dev", "eth0", ns=ns)
            _ip("link", "set", "eth0", "up", ns=ns)
            _ip("route", "add", "default", "dev", "eth0", ns=ns)

    def exec_argv(self, host: str, argv: list[str]) -> list[str]:
        """``argv`` run inside ``host``'s namespace (``ip netns exec`` execs it: same process id)."""
        return ["ip", "netns", "exec", self.ns[host], *argv]

    def set_link(self, host: str, up: bool) -> None:
        """Plug (``up``) or unplug ``host``'s cable at the bridge."""
        _ip("link", "set", self.port[host], "up" if up else "down", ns=self.bridge_ns)

    def set_multicast(self, on: bool) -> None:
        """Let the bridge forward multicast (DDS's default discovery) to the hosts, or drop it all."""
        for port in self.port.values():
            argv = ["bridge", "-n", self.bridge_ns, "link", "set", "dev", port, "mcast_flood", "on" if on else "off"]
            res = subprocess.run(argv, capture_output=True, text=True, timeout=30)
            if res.returncode != 0:
                raise RuntimeError(f"{' '.join(argv)}: {res.stderr.strip()}")

    def namespaces(self) -> list[str]:
        return [self.bridge_ns, *self.ns.values()]

    @staticmethod
    def existing() -> set[str]:
        out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        return {line.split()[0] for line in out.splitlines() if line.strip()}

    def close(self) -> None:
        """Kill what still runs inside the namespaces (only this LAN's own processes can be
        there), then delete them; the veth links and the bridge go with them."""
        for ns in reversed(self._made):
            pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            if pids:
                time.sleep(0.2)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()

    def __enter__(self) -> Lan:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
