"""A userspace Ethernet switch with a lossy, delayed link between two of its ports.

The kernels of the development machines and CI have no `sch_netem`, so the split-deployment
test impairs the ground<->air link here instead: this process runs in the switch namespace,
reads every frame arriving on its ports (AF_PACKET), floods it to the other ports, and for
frames between the two impaired ports drops a seeded-random fraction and delays the rest.
The impairment is read from a small JSON control file ({"loss": 0.2, "delay_ms": 200}; loss 1
is a cut) that the test rewrites; it applies to both directions. UDP checksums of forwarded
IPv4 frames are zeroed (legal for IPv4 UDP): frames taken from a veth can carry a checksum
the sender's stack left to offload. Only a datagram's first fragment carries the UDP header:
later fragments of a large (IP-fragmented) datagram, e.g. Fast DDS's discovery data, are
forwarded untouched (zeroing "their checksum" would corrupt two payload bytes).

Bounded: exits after --max-s seconds, or when the control file says {"stop": true}.
Usage: netem_switch.py --ports p_gs,p_air,p_sim --impair p_gs,p_air --control FILE
"""

import argparse
import heapq
import json
import os
import random
import select
import socket
import time

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4


def zero_udp_checksum(frame):
    # Ethernet (14 bytes, no VLAN) + IPv4 + UDP: checksum at UDP offset 6.
    if len(frame) < 42 or frame[12:14] != b"\x08\x00" or frame[23] != 17:
        return frame
    # Fragment offset (low 13 bits of IPv4 bytes 6-7): only offset 0 holds the UDP header.
    if ((frame[20] & 0x1F) << 8 | frame[21]) != 0:
        return frame
    ihl = (frame[14] & 0x0F) * 4
    off = 14 + ihl + 6
    if len(frame) < off + 2:
        return frame
    return frame[:off] + b"\x00\x00" + frame[off + 2:]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ports", required=True)
    ap.add_argument("--impair", required=True, help="the two ports of the impaired link")
    ap.add_argument("--control", required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-s", type=float, default=1200.0)
    args = ap.parse_args()
    names = args.ports.split(",")
    impaired = frozenset(args.impair.split(","))
    socks = {}
    for n in names:
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        s.bind((n, 0))
        s.setblocking(False)
        socks[n] = s
    by_fd = {s.fileno(): n for n, s in socks.items()}
    # tests/ros/split.sh starts the test only after this line: frames sent before the ports
    # are bound (the nodes' first discovery announcements) would be lost.
    print(f"netem_switch: ready on {names}", flush=True)
    rng = random.Random(args.seed)
    conf = {"loss": 0.0, "delay_ms": 0.0}
    conf_mtime = None
    queue = []  # (due, seq, port, frame)
    seq = 0
    start = time.monotonic()
    counts = {"forwarded": 0, "dropped": 0, "delayed": 0}
    while time.monotonic() - start < args.max_s:
        try:
            st = os.stat(args.control)
            if st.st_mtime_ns != conf_mtime:
                conf_mtime = st.st_mtime_ns
                with open(args.control, encoding="utf-8") as f:
                    conf.update(json.load(f))
                if conf.get("stop"):
                    break
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        now = time.monotonic()
        timeout = 0.02
        if queue:
            timeout = max(0.0, min(timeout, queue[0][0] - now))
        ready, _, _ = select.select(list(socks.values()), [], [], timeout)
        for s in ready:
            src = by_fd[s.fileno()]
            while True:
                try:
                    frame, addr = s.recvfrom(65535)
                except BlockingIOError:
                    break
                if addr[2] == PACKET_OUTGOING:
                    continue
                frame = zero_udp_checksum(frame)
                for dst in names:
                    if dst == src:
                        continue
                    if frozenset((src, dst)) == impaired:
                        if rng.random() < conf["loss"]:
                            counts["dropped"] += 1
                            continue
                        if conf["delay_ms"] > 0:
                            seq += 1
                            heapq.heappush(queue, (time.monotonic() + conf["delay_ms"] / 1e3, seq, dst, frame))
                            counts["delayed"] += 1
                            continue
                    try:
                        socks[dst].send(frame)
                        counts["forwarded"] += 1
                    except OSError:
                        pass
        now = time.monotonic()
        while queue and queue[0][0] <= now:
            _, _, dst, frame = heapq.heappop(queue)
            try:
                socks[dst].send(frame)
                counts["forwarded"] += 1
            except OSError:
                pass
    print(f"netem_switch: {counts}", flush=True)


if __name__ == "__main__":
    main()
