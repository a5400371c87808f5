"""Link impairment (delay, jitter, loss) in user space, for kernels without ``sch_netem``.

``tc qdisc ... netem`` is the standard tool, and :mod:`socbots_tools.hosts` uses it when the kernel has it.
Where it does not (this project's CI kernel has no ``CONFIG_NET_SCH_NETEM`` and loads no modules), a host's
packets go through an ``iptables ... -j NFQUEUE --queue-bypass`` rule to this program, which holds each
packet's verdict for its delay (uniform jitter of +-``jitter_ms``, as netem draws it without a distribution
table) and drops a fraction ``loss``. It speaks the kernel's nfnetlink_queue protocol directly over a netlink
socket (no libnetfilter_queue), and asks for packet metadata only (``NFQNL_COPY_META``): it never reads a payload.

With ``--queue-bypass`` on the rule, the kernel lets packets through unchanged whenever no program is bound
to the queue, so a crashed impairer never cuts a link.

The timing core (:class:`Impairment`) has no sockets and is tested on its own.
"""
from __future__ import annotations

import argparse
import heapq
import os
import random
import select
import signal
import socket
import struct
import sys
import time
from dataclasses import dataclass, field

from msgs_json.seeding import master_seed

NETLINK_NETFILTER = 12
NFNL_SUBSYS_QUEUE = 3
NFQNL_MSG_PACKET, NFQNL_MSG_VERDICT, NFQNL_MSG_CONFIG = 0, 1, 2
NFQA_CFG_CMD, NFQA_CFG_PARAMS, NFQA_CFG_QUEUE_MAXLEN = 1, 2, 3
NFQNL_CFG_CMD_BIND, NFQNL_CFG_CMD_UNBIND = 1, 2
NFQNL_COPY_META = 1
NFQA_PACKET_HDR, NFQA_VERDICT_HDR = 1, 2
NF_DROP, NF_ACCEPT = 0, 1
NLM_F_REQUEST, NLM_F_ACK = 1, 4
NLMSG_ERROR, NLMSG_DONE = 2, 3
NLA_TYPE_MASK = 0x3FFF


@dataclass
class Impairment:
    """Which packets to drop and when to release the others: the netem model, no I/O."""
    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0  # fraction 0..1
    seed: int = 0
    _rng: random.Random = field(init=False, repr=False)
    _heap: list = field(default_factory=list, init=False, repr=False)
    counts: dict = field(default_factory=lambda: {"seen": 0, "dropped": 0, "released": 0}, init=False)

    def __post_init__(self):
        if self.delay_s < 0 or self.jitter_s < 0 or not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"impairment out of range: delay {self.delay_s} s, jitter {self.jitter_s} s, "
                             f"loss {self.loss} (delay and jitter >= 0, loss in 0..1)")
        self._rng = random.Random(self.seed)

    def arrive(self, packet_id: int, now: float) -> bool:
        """A packet arrived; False = drop it now, True = held until :meth:`due` releases it."""
        self.counts["seen"] += 1
        if self.loss and self._rng.random() < self.loss:
            self.counts["dropped"] += 1
            return False
        d = self.delay_s + (self._rng.uniform(-self.jitter_s, self.jitter_s) if self.jitter_s else 0.0)
        heapq.heappush(self._heap, (now + max(0.0, d), packet_id))
        return True

    def due(self, now: float) -> list[int]:
        """The ids whose time has come, in release order."""
        out = []
        while self._heap and self._heap[0][0] <= now:
            out.append(heapq.heappop(self._heap)[1])
        self.counts["released"] += len(out)
        return out

    def next_due(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    def held(self) -> int:
        return len(self._heap)


# ---------------------------------------------------------------------------------------------- netlink

def _attr(kind: int, payload: bytes) -> bytes:
    n = 4 + len(payload)
    return struct.pack("=HH", n, kind) + payload + b"\0" * ((4 - n % 4) % 4)


def _msg(msg_type: int, flags: int, seq: int, queue: int, attrs: bytes) -> bytes:
    body = struct.pack("=BB", socket.AF_UNSPEC, 0) + struct.pack("!H", queue) + attrs
    return struct.pack("=IHHII", 16 + len(body), (NFNL_SUBSYS_QUEUE << 8) | msg_type, flags, seq, 0) + body


def _attrs(buf: bytes, off: int, end: int) -> dict[int, bytes]:
    out = {}
    while off + 4 <= end:
        n, kind = struct.unpack_from("=HH", buf, off)
        if n < 4:
            break
        out[kind & NLA_TYPE_MASK] = buf[off + 4: off + n]
        off += (n + 3) & ~3
    return out


def packet_ids(buf: bytes) -> list[int]:
    """The packet ids of the NFQNL_MSG_PACKET messages in one netlink datagram (errors raise OSError)."""
    ids, off = [], 0
    while off + 16 <= len(buf):
        n, kind, _flags, _seq, _pid = struct.unpack_from("=IHHII", buf, off)
        if n < 16:
            break
        if kind == NLMSG_ERROR:
            err = -struct.unpack_from("=i", buf, off + 16)[0]
            if err:
                raise OSError(err, f"nfnetlink_queue: {os.strerror(err)}")
        elif kind == (NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET:
            hdr = _attrs(buf, off + 20, off + n).get(NFQA_PACKET_HDR)
            if hdr and len(hdr) >= 4:
                ids.append(struct.unpack_from("!I", hdr)[0])
        off += (n + 3) & ~3
    return ids


class Queue:
    """One nfnetlink_queue, bound with metadata-only copies."""

    def __init__(self, num: int, maxlen: int = 20000):
        self.num = num
        self.sock = socket.socket(socket.AF_NETLINK, socket.SOCK_RAW, NETLINK_NETFILTER)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind((0, 0))
        self.seq = 0
        self._config(_attr(NFQA_CFG_CMD, struct.pack("!BBH", NFQNL_CFG_CMD_BIND, 0, 0)))
        self._config(_attr(NFQA_CFG_PARAMS, struct.pack("!IB", 0, NFQNL_COPY_META)))
        self._config(_attr(NFQA_CFG_QUEUE_MAXLEN, struct.pack("!I", maxlen)))

    def _config(self, attrs: bytes) -> None:
        self.seq += 1
        self.sock.send(_msg(NFQNL_MSG_CONFIG, NLM_F_REQUEST | NLM_F_ACK, self.seq, self.num, attrs))
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            r, _, _ = select.select([self.sock], [], [], 0.2)
            if not r:
                continue
            buf = self.sock.recv(65536)
            n, kind = struct.unpack_from("=IH", buf)
            if kind == NLMSG_ERROR:
                packet_ids(buf)  # raises on a non-zero error
                return
        raise OSError(f"nfnetlink_queue {self.num}: no answer to a config message")

    def verdict(self, packet_id: int, verdict: int) -> None:
        self.sock.send(_msg(NFQNL_MSG_VERDICT, NLM_F_REQUEST, 0, self.num,
                            _attr(NFQA_VERDICT_HDR, struct.pack("!II", verdict, packet_id))))

    def close(self) -> None:
        try:
            self._config(_attr(NFQA_CFG_CMD, struct.pack("!BBH", NFQNL_CFG_CMD_UNBIND, 0, 0)))
        except OSError:
            pass
        self.sock.close()


def serve(queue_num: int, imp: Impairment, ready_file: str = "") -> dict:
    """Hold and release packets until SIGTERM/SIGINT; returns the counts."""
    q = Queue(queue_num)
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(1))
    if ready_file:
        with open(ready_file, "w") as f:
            f.write(f"{os.getpid()}\n")
    overruns = 0
    try:
        while not stop:
            now = time.monotonic()
            for pid in imp.due(now):
                q.verdict(pid, NF_ACCEPT)
            nd = imp.next_due()
            timeout = 0.5 if nd is None else max(0.0, nd - time.monotonic())
            try:
                r, _, _ = select.select([q.sock], [], [], timeout)
            except InterruptedError:
                continue
            if not r:
                continue
            try:
                buf = q.sock.recv(1 << 16)
            except OSError as exc:  # ENOBUFS: the kernel dropped notifications; those packets stay queued
                overruns += 1
                print(f"netem: queue {queue_num}: {exc}", file=sys.stderr)
                continue
            now = time.monotonic()
            for pid in packet_ids(buf):
                if not imp.arrive(pid, now):
                    q.verdict(pid, NF_DROP)
    finally:
        for pid in imp.due(float("inf")):  # release what is held: nothing is kept back at exit
            q.verdict(pid, NF_ACCEPT)
        q.close()
    return {**imp.counts, "overruns": overruns}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m socbots_tools.netem", description=__doc__.split("\n\n")[0])
    p.add_argument("--queue", type=int, default=0, help="NFQUEUE number (default 0)")
    p.add_argument("--delay-ms", type=float, default=0.0, help="added delay per packet, ms")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="uniform jitter, +- ms")
    p.add_argument("--loss", type=float, default=0.0, help="loss, percent")
    p.add_argument("--seed", type=master_seed, default=0, help="seed of the loss and jitter draws")
    p.add_argument("--ready-file", default="", help="write the pid here once the queue is bound")
    a = p.parse_args(argv)
    try:
        imp = Impairment(a.delay_ms / 1000.0, a.jitter_ms / 1000.0, a.loss / 100.0, a.seed)
        counts = serve(a.queue, imp, a.ready_file)
    except (ValueError, OSError) as exc:
        print(f"netem: {exc}", file=sys.stderr)
        return 2
    print(f"netem: queue {a.queue}: {counts}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
