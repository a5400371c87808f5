"""Robots on separate hosts: network namespaces on a bridge (socbots_tools.hosts), link impairment in user
space (socbots_tools.netem), and the lockstep graph across hosts against the same seed on one host."""
import os
import subprocess
import sys

import pytest

from graph import wait_until
from socbots_tools import hosts as H
from socbots_tools.netem import Impairment, _attr, packet_ids


# ------------------------------------------------------------------------------- no root, no processes

def test_impairment_drops_the_loss_fraction_and_releases_the_rest_after_delay_within_jitter():
    imp = Impairment(delay_s=0.020, jitter_s=0.005, loss=0.05, seed=1)
    kept = [i for i in range(20000) if imp.arrive(i, now=1.0)]
    assert 0.04 < 1 - len(kept) / 20000 < 0.06, f"loss {1 - len(kept) / 20000:.3f}, asked 0.05"
    assert imp.due(1.0149) == [], "a packet left before delay - jitter"
    released = imp.due(1.0251)
    assert sorted(released) == kept and imp.held() == 0, "not every kept packet was released by delay + jitter"
    exact = Impairment(delay_s=0.002)
    for i in range(5):
        exact.arrive(i, now=float(i))
    assert exact.due(2.0019) == [0, 1] and exact.due(4.002) == [2, 3, 4], "fixed delay released out of order"


def test_impairment_refuses_values_out_of_range():
    with pytest.raises(ValueError, match="loss"):
        Impairment(loss=1.5)
    with pytest.raises(H.HostsError, match="jitter"):
        H.Link(delay_ms=1, jitter_ms=2)
    with pytest.raises(H.HostsError, match="loss"):
        H.Link(loss_pct=101)


def test_packet_ids_parses_queued_packet_messages_and_raises_on_netlink_errors():
    import struct
    hdr = _attr(1, struct.pack("!IHB", 4242, 0x0800, 3))
    body = struct.pack("=BB", 0, 0) + struct.pack("!H", 0) + hdr
    msg = struct.pack("=IHHII", 16 + len(body), (3 << 8) | 0, 0, 0, 0) + body
    assert packet_ids(msg + msg) == [4242, 4242]
    err = struct.pack("=IHHII", 36, 2, 0, 0, 0) + struct.pack("=i", -1) + b"\0" * 16
    with pytest.raises(OSError, match="nfnetlink_queue"):
        packet_ids(err)


def test_hosts_are_addressed_inside_the_subnet_and_place_the_simulator_alone():
    h = H.Hosts("sbx", 5)
    assert [h.address(i) for i in range(5)] == [f"10.77.0.{i}" for i in range(1, 6)]
    place = h.placement()
    assert place("sim", ["socbots", "sim"]) == ["ip", "netns", "exec", "sbx-h0", "socbots", "sim"]
    assert [place(f"robot_{k}", ["x"])[3] for k in range(1, 7)] == ["sbx-h1", "sbx-h2", "sbx-h3", "sbx-h4",
                                                                     "sbx-h1", "sbx-h2"]
    with pytest.raises(H.HostsError, match="no address"):
        H.host_address("10.77.0.0/30", 2)


# ------------------------------------------------------------------------------- root, real namespaces

def _skip_unless_hosts(impaired: bool = False):
    why = H.impairment_unavailable() if impaired else H.unavailable()
    if why:
        pytest.skip(f"test hosts unavailable: {why}")


@pytest.fixture
def prefix(spawns):
    """A prefix of this session's own; hosts a crashed session left behind are removed first, and this
    test's are removed in finally."""
    _skip_unless_hosts()
    H.down_stale("sbt")
    p = f"sbt{os.getpid()}"
    try:
        yield p
    finally:
        H.down(p)
    assert not H.namespaces(p), f"namespaces left after down: {H.namespaces(p)}"


def _root_links() -> set[str]:
    return set(subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout.split("\n"))


def test_hosts_up_builds_namespaces_on_a_bridge_and_down_removes_them_even_with_processes_left(prefix):
    root_before = subprocess.run(["ip", "-o", "addr"], capture_output=True, text=True).stdout
    links_before = _root_links()
    hosts = H.up(3, prefix)
    st = H.status(prefix)
    assert sorted(st["namespaces"]) == sorted([f"{prefix}-br", *(hosts.ns(i) for i in range(3))]), st
    assert [st["namespaces"][hosts.ns(i)]["addresses"] for i in range(3)] == [["10.77.0.1"], ["10.77.0.2"],
                                                                              ["10.77.0.3"]], st
    assert subprocess.run(["ip", "-o", "addr"], capture_output=True, text=True).stdout == root_before, \
        "the root namespace's addresses changed"
    assert _root_links() == links_before, "an interface appeared in the root namespace"
    # host 1 reaches host 2 over the bridge (UDP echo), and not the root namespace's loopback world
    server = subprocess.Popen(hosts.argv(2, [sys.executable, "-c", (
        "import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(('0.0.0.0', 9999)); "
        "s.settimeout(20); d, a = s.recvfrom(64); s.sendto(d, a)")]))
    client = ("import socket, time; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(0.2)\n"
              "for _ in range(50):\n"
              "    s.sendto(b'hi', ('10.77.0.3', 9999))\n"
              "    try:\n        print(s.recvfrom(64)[0].decode()); break\n    except socket.timeout: pass\n")
    out = subprocess.run(hosts.argv(1, [sys.executable, "-c", client]), capture_output=True, text=True, timeout=30)
    assert out.stdout.strip() == "hi", f"host 1 got no echo from host 2: {out.stdout!r} {out.stderr!r}"
    server.wait(timeout=10)
    # a "crashed" run: a process left inside a host; down ends it and removes every namespace
    left = subprocess.Popen(hosts.argv(1, ["sleep", "600"]))
    wait_until(lambda: left.pid in H.ns_pids(hosts.ns(1)), 10, "the sleeper inside host 1")
    removed = H.down(prefix)
    assert sorted(removed) == sorted(st["namespaces"]) and not H.namespaces(prefix), removed
    assert left.wait(timeout=10) is not None, "the process left inside a host still runs"


def _shm_maps(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/maps") as f:
            return sum("/dev/shm/fastrtps" in line for line in f)
    except OSError:
        return 0


SECONDS = 20.0
SEED = 3


def test_lockstep_graph_across_five_hosts_matches_the_one_host_run_in_tick_structure(prefix):
    """The simulator on host 0 and four pattern robots on hosts 1..4, a 2 ms delay on every link end
    (8 ms per lockstep round trip) where the machine can impair links (sch_netem, or iptables for the NFQUEUE
    fallback; otherwise no added delay), discovery over the subnet and UDP only; against the same seed on one
    host (the default graph)."""
    impair = not H.impairment_unavailable()
    from socbots_tools.graph_bench import run_pattern_graph
    from socbots_tools.graph_bench import run_on_hosts
    one = run_pattern_graph(4, SECONDS, SEED, lockstep=True)
    assert one is not None, "the one-host graph failed (see stderr)"
    hosts = H.up(5, prefix, link=H.Link(delay_ms=2.0) if impair else None)
    shm = {}

    def watch(graph):  # no process on a test host may use Fast DDS shared memory (machines share none)
        for c in graph.children:
            if c.alive():
                shm[c.name] = max(shm.get(c.name, 0), _shm_maps(c.popen.pid))
    many = run_on_hosts(hosts, 4, SECONDS, SEED, lockstep=True, on_poll=watch)
    assert many is not None, "the graph across hosts failed (see stderr)"
    if impair:
        assert H.status(prefix)["namespaces"][hosts.ns(1)]["nfqueue"] or H._netem_in_kernel(), "no delay was applied"
    a, b = one["summary"], many["summary"]
    assert a["ticks"] == b["ticks"] == round(SECONDS / 0.1), (a["ticks"], b["ticks"])
    for rid in range(1, 5):
        for name, s in (("one host", a), ("across hosts", b)):
            c = s["counts"][f"robot_{rid}"]
            # every tick answered exactly once (a repeat of the start-up handshake's bundle is not answered again)
            assert c.get("cmd_vel_received", 0) == s["ticks"], f"{name}: robot_{rid} answered {c} of {s['ticks']} ticks"
            assert not c.get("lockstep_timeouts") and not c.get("watchdog_stops"), f"{name}: robot_{rid}: {c}"
        wa, wb = a["world_stats"][str(rid)], b["world_stats"][str(rid)]
        # the same world: constant commands in lockstep give the same collisions
        assert wa["robot_collisions"] == wb["robot_collisions"], (rid, wa, wb)
        # radio: 6 bytes, at most 1 Hz (the simulator drops and counts anything else), heard across hosts
        assert wb["radio_dropped_size"] == wb["radio_dropped_rate"] == 0, (rid, wb)
        assert abs(wa["radio_sent"] - wb["radio_sent"]) <= 1 and wb["radio_sent"] <= SECONDS + 1, (rid, wa, wb)
        assert wb["radio_rx"] > 0, f"robot_{rid} heard no radio across hosts: {wb}"
    assert shm and not any(shm.values()), f"processes on test hosts mapped Fast DDS shared memory: {shm}"


def test_without_multicast_the_graph_across_hosts_finds_its_peers_through_ros_static_peers(prefix):
    """A network without multicast (every multicast packet dropped in and out of each host): discovery
    then needs ROS_STATIC_PEERS, the unicast addresses of the other hosts."""
    import shutil
    if not shutil.which("iptables"):
        pytest.skip("blocking multicast needs the iptables program")
    from socbots_tools.graph_bench import run_pattern_graph
    hosts = H.up(3, prefix, multicast=False)
    for i in range(3):
        rules = subprocess.run(hosts.argv(i, ["iptables", "-w", "-S"]), capture_output=True, text=True).stdout
        assert rules.count("-d 224.0.0.0/4 -j DROP") == 2, f"host {i} does not drop multicast both ways:\n{rules}"
    peers = ";".join(hosts.address(i) for i in range(3))
    res = run_pattern_graph(2, 3.0, SEED, lockstep=True, place=hosts.placement(),
                            extra_env={**H.HOST_DDS_ENV, "ROS_STATIC_PEERS": peers})
    assert res is not None, "the graph with static peers failed (see stderr)"
    # found: every robot answers (without static peers none does: 0 of the ticks); a lockstep timeout under a
    # heavily loaded machine is not what this test is about
    for rid in (1, 2):
        got = res["summary"]["counts"][f"robot_{rid}"].get("cmd_vel_received", 0)
        assert got >= 0.9 * res["summary"]["ticks"], f"robot_{rid} answered {got} of {res['summary']['ticks']} ticks"
