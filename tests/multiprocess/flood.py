"""Another program on the bus: frames at a steady rate for a while, from a process of its own.

    python flood.py --port P --mode random|wrong-dlc [--rate-hz 3000] [--seconds 5]

``random``: random data on random 11-bit ids of other devices (every id except those this
bus's own protocol gives a meaning to: NMT, SYNC, TIME, and the COB-IDs of nodes 1..8 and the
host, docs/protocol.md §2). ``wrong-dlc``: frames on the drives' own COB-IDs (RPDO1..3, SDO
requests, and TPDO1/2, EMCY, heartbeats as if from a drive) with a length their protocol
never uses. Sends on the interface-local udp_multicast group only. Prints the count sent.
"""

from __future__ import annotations

import argparse
import random
import time

import can

GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"


def _ours(cid: int) -> bool:
    if cid in (0x000, 0x080, 0x100, 0x77F):
        return True
    node = cid & 0x7F
    return 1 <= node <= 8 and cid >> 7 in (1, 3, 4, 5, 6, 7, 8, 9, 0xA, 0xB, 0xC, 0xE)  # EMCY .. heartbeat


FOREIGN = [c for c in range(0x800) if not _ours(c)]
#: (id base, the length the protocol uses there)
DRIVE_IDS = [(0x200, 3), (0x300, 7), (0x400, 8), (0x600, 8), (0x180, 8), (0x280, 5),
             (0x080, 8), (0x700, 1)]


def _frame(rng: random.Random, mode: str) -> can.Message:
    if mode == "random":
        n = rng.randrange(9)
        return can.Message(arbitration_id=rng.choice(FOREIGN), data=rng.randbytes(n),
                           is_extended_id=False)
    base, right = rng.choice(DRIVE_IDS)
    n = rng.choice([k for k in range(9) if k != right])
    return can.Message(arbitration_id=base + rng.randint(1, 8), data=rng.randbytes(n),
                       is_extended_id=False)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--mode", choices=["random", "wrong-dlc"], required=True)
    ap.add_argument("--rate-hz", type=float, default=3000.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=args.port, receive_own_messages=False)
    sent = 0
    t0 = time.monotonic()
    try:
        while (now := time.monotonic() - t0) < args.seconds:
            due = int(now * args.rate_hz) + 1
            while sent < due:
                bus.send(_frame(rng, args.mode))
                sent += 1
            time.sleep(0.001)
    finally:
        bus.shutdown()
    print(f"sent {sent} frames in {time.monotonic() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
