"""Test hosts on one machine: N network namespaces joined by a Linux bridge (``socbots hosts up|down|status``).

Layout for prefix P and N hosts (everything lives inside namespaces; the root namespace gets no interface,
address or route, so nothing is left on the machine's own network if a run crashes):

- ``P-br``: the bridge ``br0`` (multicast snooping off, so DDS discovery multicast floods like a plain switch)
  with one port ``h<i>`` per host;
- ``P-h<i>`` (i = 0..N-1): host i, with loopback and ``eth0`` (a veth whose peer is the bridge port ``h<i>``),
  address ``<subnet>.<i+1>/<len>`` (10.77.0.1, 10.77.0.2, ...) and a route for multicast. By convention host 0
  runs the simulator and hosts 1.. the robots.

Link impairment per host link, both directions, like ``netem`` on both ends of a cable: each packet that leaves
or enters host i through ``eth0`` is delayed by ``delay_ms`` (+- ``jitter_ms``) and lost with probability
``loss_pct``; a packet from host a to host b thus crosses two impaired link ends. Backends: ``tc netem`` on
``eth0`` and on the bridge port when the kernel has ``sch_netem``; otherwise ``iptables -j NFQUEUE
--queue-bypass`` in the host and :mod:`socbots_tools.netem` holding the verdicts (needs the iptables program).

``down`` removes every namespace whose name starts with ``P-``, after ending the processes still inside it
(``ip netns pids``), so it also cleans up after a crash. Root only. No ROS here.
"""
from __future__ import annotations

import argparse
import contextlib
import ipaddress
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field

from socbots_tools.argtypes import SEED, integer, number

DEFAULT_PREFIX = "sbh"
DEFAULT_SUBNET = "10.77.0.0/24"
IFACE = "eth0"

# what a DDS process on a test host needs (the project default stays LOCALHOST on one machine):
# discovery beyond loopback, and UDP only (Fast DDS would otherwise offer its shared-memory transport)
HOST_DDS_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


class HostsError(RuntimeError):
    pass


@dataclass
class Link:
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss_pct: float = 0.0

    def __post_init__(self):
        if self.delay_ms < 0 or self.jitter_ms < 0 or not 0 <= self.loss_pct <= 100:
            raise HostsError(f"link impairment out of range: delay {self.delay_ms} ms, jitter {self.jitter_ms} ms, "
                             f"loss {self.loss_pct} % (delay, jitter >= 0; loss 0..100)")
        if self.jitter_ms > self.delay_ms:
            raise HostsError(f"jitter {self.jitter_ms} ms exceeds the delay {self.delay_ms} ms")

    def impaired(self) -> bool:
        return bool(self.delay_ms or self.loss_pct)


@dataclass
class Hosts:
    prefix: str
    n: int
    subnet: str = DEFAULT_SUBNET
    links: list[Link] = field(default_factory=list)
    backend: str = "none"

    @classmethod
    def attach(cls, prefix: str) -> "Hosts":
        """The hosts that :func:`up` built under ``prefix``, counted from their namespaces; HostsError if none."""
        n = sum(1 for ns in namespaces(prefix) if not ns.endswith("-br"))
        if not n:
            raise HostsError(f"no hosts with prefix {prefix} (run `socbots hosts up` first)")
        return cls(prefix, n, links=[Link()] * n)

    def ns(self, i: int) -> str:
        return host_ns(self.prefix, i)

    def address(self, i: int) -> str:
        return host_address(self.subnet, i)

    def argv(self, i: int, argv: list[str]) -> list[str]:
        """``argv`` run on host i."""
        return ["ip", "netns", "exec", self.ns(i), *argv]

    def placement(self):
        """``place(name, argv)`` for a graph: the simulator on host 0, robot k on host 1 + (k - 1) mod (N - 1)
        (with one host, everything on it)."""
        def place(name: str, argv: list[str]) -> list[str]:
            if name == "sim" or self.n == 1:
                return self.argv(0, argv)
            k = int(name.rsplit("_", 1)[1])
            return self.argv(1 + (k - 1) % (self.n - 1), argv)
        return place

    def to_dict(self) -> dict:
        return {"prefix": self.prefix, "hosts": self.n, "subnet": self.subnet, "backend": self.backend,
                "namespaces": [self.ns(i) for i in range(self.n)], "bridge": bridge_ns(self.prefix),
                "addresses": [self.address(i) for i in range(self.n)], "links": [asdict(k) for k in self.links]}


def bridge_ns(prefix: str) -> str:
    return f"{prefix}-br"


def host_ns(prefix: str, i: int) -> str:
    return f"{prefix}-h{i}"


def host_address(subnet: str, i: int) -> str:
    net = ipaddress.ip_network(subnet)
    if i + 1 >= net.num_addresses - 1:
        raise HostsError(f"subnet {subnet} has no address for host {i}")
    return str(net.network_address + i + 1)


def _run(*argv: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(list(argv), capture_output=True, text=True)
    if check and r.returncode != 0:
        raise HostsError(f"`{' '.join(argv)}` failed: {(r.stderr or r.stdout).strip()}")
    return r


def unavailable() -> str | None:
    """Why test hosts cannot be built here (None: they can)."""
    if sys.platform != "linux":
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "building network namespaces needs root"
    if not shutil.which("ip"):
        return "the `ip` program (iproute2) is not installed"
    r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    if r.returncode != 0:
        return f"`ip netns` is unavailable: {r.stderr.strip()}"
    return None


def impairment_unavailable() -> str | None:
    """Why no link impairment backend works here (None: one does)."""
    why = unavailable()
    if why:
        return why
    if _netem_in_kernel():
        return None
    if not shutil.which("iptables"):
        return ("the kernel has no sch_netem and the `iptables` program (for the NFQUEUE fallback) is not "
                "installed (Debian: apt-get install iptables)")
    return None


_NETEM: bool | None = None


def _netem_in_kernel() -> bool:
    """Whether ``tc ... netem`` works, tried on a dummy link in a throwaway namespace."""
    global _NETEM
    if _NETEM is None:
        ns = f"sbprobe{os.getpid()}"
        try:
            _run("ip", "netns", "add", ns)
            _run("ip", "-n", ns, "link", "set", "lo", "up")
            _NETEM = _run("tc", "-n", ns, "qdisc", "add", "dev", "lo", "root", "netem", "delay", "1ms",
                          check=False).returncode == 0
        except (HostsError, FileNotFoundError):
            _NETEM = False
        finally:
            _run("ip", "netns", "del", ns, check=False)
    return _NETEM


def namespaces(prefix: str) -> list[str]:
    r = _run("ip", "netns", "list", check=False)
    names = [line.split()[0] for line in r.stdout.splitlines() if line.strip()]
    return sorted(n for n in names if n.startswith(f"{prefix}-"))


def ns_pids(ns: str) -> list[int]:
    r = _run("ip", "netns", "pids", ns, check=False)
    return [int(x) for x in r.stdout.split() if x.isdigit()]


def up(n: int, prefix: str = DEFAULT_PREFIX, subnet: str = DEFAULT_SUBNET, link: Link | None = None,
       impaired_hosts: list[int] | None = None, backend: str = "auto", seed: int = 0,
       multicast: bool = True) -> Hosts:
    """Build N hosts (replacing any left with this prefix); ``link`` on every host in ``impaired_hosts``
    (default: all). ``multicast=False`` drops every multicast packet in and out of each host (iptables), as
    on networks without multicast: DDS then finds its peers only through ROS_STATIC_PEERS."""
    why = unavailable()
    if why:
        raise HostsError(why)
    if n < 1 or n > 250:
        raise HostsError(f"--hosts must be 1..250, not {n}")
    if not prefix or len(prefix) > 20 or not prefix.replace("_", "").isalnum():
        raise HostsError(f"prefix {prefix!r}: 1..20 letters, digits or _")
    down(prefix)
    link = link or Link()
    hosts = Hosts(prefix, n, subnet, links=[Link() for _ in range(n)])
    net = ipaddress.ip_network(subnet)
    br = bridge_ns(prefix)
    try:
        _run("ip", "netns", "add", br)
        _run("ip", "-n", br, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
        _run("ip", "-n", br, "link", "set", "br0", "up")
        for i in range(n):
            ns = hosts.ns(i)
            _run("ip", "netns", "add", ns)
            # both ends are created inside their namespaces: the root namespace never holds them
            _run("ip", "link", "add", IFACE, "netns", ns, "type", "veth", "peer", "name", f"h{i}", "netns", br)
            _run("ip", "-n", br, "link", "set", f"h{i}", "master", "br0", "up")
            _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "-n", ns, "addr", "add", f"{hosts.address(i)}/{net.prefixlen}", "dev", IFACE)
            _run("ip", "-n", ns, "link", "set", IFACE, "up")
            _run("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", IFACE)
        if not multicast:
            if not shutil.which("iptables"):
                raise HostsError("blocking multicast needs the `iptables` program (Debian: apt-get install iptables)")
            for i in range(n):
                for chain in ("OUTPUT", "INPUT"):  # inserted first: ahead of any NFQUEUE rule
                    _run("ip", "netns", "exec", hosts.ns(i), "iptables", "-w", "-I", chain, "1", "-d", "224.0.0.0/4",
                         "-j", "DROP")
        targets = list(range(n)) if impaired_hosts is None else impaired_hosts
        if link.impaired():
            for i in targets:
                impair(hosts, i, link, backend=backend, seed=seed + i)
        _wait_links_up(hosts)
    except BaseException:
        down(prefix)
        raise
    return hosts


def _wait_links_up(hosts: Hosts, timeout: float = 10.0) -> None:
    """Until every eth0 is up and its IPv4 address usable (no duplicate-address wait for IPv4)."""
    deadline = time.monotonic() + timeout
    while True:
        pending = [hosts.ns(i) for i in range(hosts.n)
                   if "state UP" not in _run("ip", "-n", hosts.ns(i), "link", "show", IFACE, check=False).stdout]
        if not pending:
            return
        if time.monotonic() > deadline:
            raise HostsError(f"links not up after {timeout} s: {pending}")
        time.sleep(0.05)  # poll


def impair(hosts: Hosts, i: int, link: Link, backend: str = "auto", seed: int = 0) -> str:
    """Set host i's link impairment (both directions); returns the backend used."""
    if not 0 <= i < hosts.n:
        raise HostsError(f"host {i} is not one of 0..{hosts.n - 1}")
    ns, br = hosts.ns(i), bridge_ns(hosts.prefix)
    if backend == "auto":
        backend = "netem" if _netem_in_kernel() else "nfqueue"
    _clear_impairment(hosts.prefix, i)
    if link.impaired():
        if backend == "netem":
            args = ["delay", f"{link.delay_ms}ms", f"{link.jitter_ms}ms", "loss", f"{link.loss_pct}%"]
            _run("tc", "-n", ns, "qdisc", "replace", "dev", IFACE, "root", "netem", *args)  # leaving the host
            _run("tc", "-n", br, "qdisc", "replace", "dev", f"h{i}", "root", "netem", *args)  # entering it
        elif backend == "nfqueue":
            _start_nfqueue(ns, link, seed)
        else:
            raise HostsError(f"unknown impairment backend {backend!r} (auto, netem, nfqueue)")
    hosts.links[i] = link
    hosts.backend = backend if link.impaired() else hosts.backend
    return backend


def _state_dir() -> str:
    d = "/run/socbots-hosts" if os.access("/run", os.W_OK) else os.path.join("/tmp", "socbots-hosts")
    os.makedirs(d, exist_ok=True)
    return d


def _start_nfqueue(ns: str, link: Link, seed: int) -> None:
    if not shutil.which("iptables"):
        raise HostsError(impairment_unavailable() or "iptables is missing")
    ready = os.path.join(_state_dir(), f"{ns}.netem.pid")
    if os.path.exists(ready):
        os.unlink(ready)
    log = open(os.path.join(_state_dir(), f"{ns}.netem.log"), "w")
    argv = ["ip", "netns", "exec", ns, sys.executable, "-m", "socbots_tools.netem", "--queue", "0",
            "--delay-ms", str(link.delay_ms), "--jitter-ms", str(link.jitter_ms), "--loss", str(link.loss_pct),
            "--seed", str(seed), "--ready-file", ready]
    # its own session: it outlives this command (`socbots hosts up`) and is ended by `down`
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    log.close()
    deadline = time.monotonic() + 15
    while not os.path.exists(ready):
        if proc.poll() is not None or time.monotonic() > deadline:
            with open(os.path.join(_state_dir(), f"{ns}.netem.log")) as f:
                raise HostsError(f"the link impairer in {ns} did not start: {f.read().strip()}")
        time.sleep(0.05)  # poll
    for rule in _nfqueue_rules():
        _run("ip", "netns", "exec", ns, "iptables", "-w", "-A", *rule)


def _nfqueue_rules() -> list[list[str]]:
    """The iptables rules that send a host's traffic through the user-space impairer (added and removed alike)."""
    return [[chain, flag, IFACE, "-j", "NFQUEUE", "--queue-num", "0", "--queue-bypass"]
            for chain, flag in (("OUTPUT", "-o"), ("INPUT", "-i"))]


def _clear_impairment(prefix: str, i: int) -> None:
    ns, br = host_ns(prefix, i), bridge_ns(prefix)
    _run("tc", "-n", ns, "qdisc", "del", "dev", IFACE, "root", check=False)
    _run("tc", "-n", br, "qdisc", "del", "dev", f"h{i}", "root", check=False)
    if shutil.which("iptables"):
        for rule in _nfqueue_rules():  # the NFQUEUE rules only (not a multicast block)
            while _run("ip", "netns", "exec", ns, "iptables", "-w", "-D", *rule, check=False).returncode == 0:
                pass
    pidfile = os.path.join(_state_dir(), f"{ns}.netem.pid")
    if os.path.exists(pidfile):
        try:
            pid = int(open(pidfile).read().strip() or 0)
        except ValueError:
            pid = 0
        if pid and pid in ns_pids(ns):
            _end([pid])
        os.unlink(pidfile)


def _end(pids: list[int], grace: float = 5.0) -> None:
    """SIGTERM these processes, SIGKILL whoever is left after ``grace``."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.05)  # poll
        pids = [p for p in pids if _alive(p)]
        if not pids:
            return


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie is dead for our purpose
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def down(prefix: str = DEFAULT_PREFIX) -> list[str]:
    """Remove every namespace named ``<prefix>-*`` after ending the processes inside it; returns the names."""
    if unavailable():
        return []
    gone = []
    for ns in namespaces(prefix):
        pids = [p for p in ns_pids(ns) if p != os.getpid()]
        if pids:
            _end(pids)
        _run("ip", "netns", "del", ns, check=False)
        for suffix in (".netem.pid", ".netem.log"):
            p = os.path.join(_state_dir(), ns + suffix)
            if os.path.exists(p):
                os.unlink(p)
        gone.append(ns)
    return gone


def down_stale(stem: str) -> list[str]:
    """Remove the hosts of prefixes ``<stem><pid>`` whose process ``pid`` is gone (crashed test sessions)."""
    if unavailable():
        return []
    prefixes = set()
    for line in _run("ip", "netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.strip() else ""
        head = name.split("-", 1)[0]
        if head.startswith(stem) and head[len(stem):].isdigit() and not _alive(int(head[len(stem):])):
            prefixes.add(head)
    return [ns for p in sorted(prefixes) for ns in down(p)]


def port_counters(prefix: str, i: int) -> dict:
    """Bytes and packets through host i's bridge port so far (``to_host``: towards it, ``from_host``: from it)."""
    r = _run("ip", "-n", bridge_ns(prefix), "-s", "-j", "link", "show", f"h{i}", check=False)
    try:
        st = json.loads(r.stdout)[0]["stats64"]
    except (json.JSONDecodeError, IndexError, KeyError):
        return {"to_host_bytes": 0, "to_host_packets": 0, "from_host_bytes": 0, "from_host_packets": 0}
    return {"to_host_bytes": st["tx"]["bytes"], "to_host_packets": st["tx"]["packets"],
            "from_host_bytes": st["rx"]["bytes"], "from_host_packets": st["rx"]["packets"]}


CLONE_NEWNET = 0x40000000


def _setns(fd: int) -> None:
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise HostsError(f"setns: {os.strerror(err)}")


@contextlib.contextmanager
def session(n: int, link: Link | None = None, stem: str = "sbs", seed: int = 0):
    """Build N hosts under a prefix of this process's own, move this process onto host 0 (the simulator's
    host: a monitor in this process then follows the graph) with the multi-host DDS settings, and undo all of
    it at the end. Call it before this process initialises rclpy. Yields the :class:`Hosts`."""
    why = impairment_unavailable() if link and link.impaired() else unavailable()
    if why:
        raise HostsError(why)
    down_stale(stem)
    prefix = f"{stem}{os.getpid()}"
    saved_env = {k: os.environ.get(k) for k in HOST_DDS_ENV}
    home = os.open("/proc/self/ns/net", os.O_RDONLY)
    try:
        hosts = up(n, prefix, link=link, seed=seed)
        fd = os.open(f"/run/netns/{hosts.ns(0)}", os.O_RDONLY)
        try:
            _setns(fd)
        finally:
            os.close(fd)
        os.environ.update(HOST_DDS_ENV)
        yield hosts
    finally:
        _setns(home)
        os.close(home)
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        down(prefix)


def status(prefix: str = DEFAULT_PREFIX) -> dict:
    """What exists with this prefix: namespaces, addresses, impairment and processes inside."""
    out = {"prefix": prefix, "namespaces": {}}
    for ns in namespaces(prefix):
        info: dict = {"pids": ns_pids(ns)}
        if not ns.endswith("-br"):
            r = _run("ip", "-n", ns, "-j", "addr", "show", IFACE, check=False)
            try:
                info["addresses"] = [a["local"] for x in json.loads(r.stdout or "[]") for a in x.get("addr_info", [])
                                     if a.get("family") == "inet"]
            except (json.JSONDecodeError, KeyError):
                info["addresses"] = []
            q = _run("tc", "-n", ns, "qdisc", "show", "dev", IFACE, check=False).stdout
            info["netem"] = "netem" in q and q.split("netem", 1)[1].split("\n")[0].strip() or ""
            if shutil.which("iptables"):
                rules = _run("ip", "netns", "exec", ns, "iptables", "-w", "-S", check=False).stdout
                info["nfqueue"] = "NFQUEUE" in rules
        out["namespaces"][ns] = info
    return out


# ------------------------------------------------------------------------------------------------ CLI

def register(subparsers) -> None:
    p = subparsers.add_parser("hosts", help="test hosts: network namespaces on a bridge, with link delay and loss",
                              description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="hosts_action", metavar="ACTION")
    u = sub.add_parser("up", help="build N hosts (replacing those left with the prefix)")
    u.add_argument("-n", "--hosts", type=integer(1, 250), default=5, help="number of hosts (default 5: simulator + 4 robots)")
    _link_args(u)
    u.add_argument("--subnet", default=DEFAULT_SUBNET, help=f"IPv4 subnet inside the namespaces ({DEFAULT_SUBNET})")
    u.add_argument("--only", type=_host_indices, default=None, metavar="I,J",
                   help="impair only these hosts, comma-separated indices 0..N-1 (default: all)")
    u.add_argument("--no-multicast", action="store_true", help="drop all multicast in and out of every host, as on "
                   "networks without it (DDS then needs ROS_STATIC_PEERS)")
    d = sub.add_parser("down", help="remove every namespace with the prefix, ending the processes inside")
    s = sub.add_parser("status", help="what exists with the prefix")
    i = sub.add_parser("impair", help="change one host's link impairment")
    i.add_argument("host", type=integer(0), help="host index")
    _link_args(i)
    for q in (u, d, s, i):
        q.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"name prefix (default {DEFAULT_PREFIX})")
        q.add_argument("--json", action="store_true", help="print one JSON object")
        q.set_defaults(func=_cli)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _link_args(p) -> None:
    p.add_argument("--delay-ms", type=number(0.0), default=0.0, help="added delay per link end and direction, ms")
    p.add_argument("--jitter-ms", type=number(0.0), default=0.0, help="jitter, +- ms")
    p.add_argument("--loss", type=number(0.0, 100.0), default=0.0, help="loss per link end and direction, percent")
    p.add_argument("--backend", default="auto", choices=["auto", "netem", "nfqueue"],
                   help="auto: tc netem if the kernel has it, else NFQUEUE + socbots_tools.netem")
    p.add_argument("--seed", type=SEED, default=0, help="seed of the NFQUEUE impairer's draws")


def _host_indices(text: str) -> list[int] | None:
    """``--only``: comma-separated host indices (>= 0; ``up`` checks them against ``--hosts``); None if empty."""
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated host indices, e.g. 1,2, got {text!r}") from None
    if any(i < 0 for i in out):
        raise argparse.ArgumentTypeError(f"host indices are >= 0, got {text!r}")
    return out or None


def _cli(args) -> int:
    try:
        if args.hosts_action == "up":
            only = args.only
            if only and max(only) >= args.hosts:  # said before anything is built
                raise HostsError(f"--only {','.join(map(str, only))}: the {args.hosts} hosts are 0..{args.hosts - 1}")
            res = up(args.hosts, args.prefix, args.subnet, Link(args.delay_ms, args.jitter_ms, args.loss), only,
                     args.backend, args.seed, multicast=not args.no_multicast).to_dict()
        elif args.hosts_action == "down":
            res = {"prefix": args.prefix, "removed": down(args.prefix)}
        elif args.hosts_action == "impair":
            link = Link(args.delay_ms, args.jitter_ms, args.loss)
            backend = impair(Hosts.attach(args.prefix), args.host, link, args.backend, args.seed)
            res = {"host": args.host, "namespace": host_ns(args.prefix, args.host), "backend": backend,
                   "link": asdict(link)}
        else:
            res = status(args.prefix)
    except HostsError as exc:
        print(f"socbots hosts: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(res) if args.json else json.dumps(res, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="hosts")
    register(p.add_subparsers(dest="command"))
    args = p.parse_args(["hosts", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
