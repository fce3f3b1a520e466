"""A second transmitter on the drives' bus, from a process of its own.

    python hostile.py --port P --mode tpdo1-ahead|sync|host-heartbeat|nmt|boot-up [--node N]

``tpdo1-ahead``: for 2 s, after every TPDO1 of node N heard, a forged one (that position plus
0.245 mm, the next period counter) 1.5 ms before the drive's next is due, just ahead of it.
``sync``: one SYNC (0x080). ``host-heartbeat``: one heartbeat of the host's node (0x77F,
OPERATIONAL). ``nmt``: one NMT "start all nodes" (000#01 00) as another master would send it.
``boot-up``: one boot-up message of node N (0x700+N, 00). ``nmt-reset``: NMT reset node N
(000#81 N): the drive itself reboots. Sends on the interface-local udp_multicast group only;
prints what it sent.
"""

from __future__ import annotations

import argparse
import struct
import time

import can

GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"
OFFSET_COUNTS = 245  # 0.245 mm at 1000 counts/mm
LEAD_S = 0.0015  # how long before the real frame the forged one goes out
_TPDO1 = struct.Struct("<iHH")  # position, statusword, period counter (docs/protocol.md)
SINGLE = {"sync": (0x080, b""), "host-heartbeat": (0x77F, b"\x05"), "nmt": (0x000, b"\x01\x00")}


def _tpdo1_ahead(bus: can.BusABC, node: int, seconds: float, period_s: float) -> int:
    """After each real TPDO1 of ``node``, a forged one ``LEAD_S`` before the next is due."""
    cid = 0x180 + node
    sent = 0
    forged: set[bytes] = set()  # the bus hands this process its own frames back
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        msg = bus.recv(left)
        if msg is None or msg.arbitration_id != cid or len(msg.data) != 8:
            continue
        if bytes(msg.data) in forged:
            forged.discard(bytes(msg.data))
            continue
        pos, status, counter = _TPDO1.unpack(bytes(msg.data))
        wait_s = msg.timestamp + period_s - LEAD_S - time.time()
        if wait_s > 0:
            time.sleep(wait_s)
        data = _TPDO1.pack(pos + OFFSET_COUNTS, status, (counter + 1) & 0xFFFF)
        forged.add(data)
        bus.send(can.Message(arbitration_id=cid, data=data, is_extended_id=False))
        sent += 1
    return sent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--mode", required=True,
                    choices=["tpdo1-ahead", "boot-up", "nmt-reset", *SINGLE])
    ap.add_argument("--node", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--period-s", type=float, default=0.01, help="the TPDO1 period")
    args = ap.parse_args()
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=args.port,
                  receive_own_messages=False)
    try:
        if args.mode == "tpdo1-ahead":
            sent = _tpdo1_ahead(bus, args.node, args.seconds, args.period_s)
            print(f"sent {sent} forged TPDO1 frames of node {args.node}")
            return 0
        if args.mode == "boot-up":
            cid, data = 0x700 + args.node, b"\x00"
        elif args.mode == "nmt-reset":
            cid, data = 0x000, bytes([0x81, args.node])
        else:
            cid, data = SINGLE[args.mode]
        bus.send(can.Message(arbitration_id=cid, data=data, is_extended_id=False))
        print(f"sent {cid:03X}#{data.hex()}")
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
