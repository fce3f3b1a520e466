"""The host's receive path survives any frame: a drive COB-ID with a length no drive sends is
recorded and dropped before python-canopen's handlers (which raise on it and would end the
receive thread), and the frames after it are handled as before."""

from __future__ import annotations

import time
import uuid

import can

from dockctl.host.transport.link import CanLink


def test_wrong_length_drive_frames_are_dropped_and_the_receive_thread_goes_on():
    channel = f"link-{uuid.uuid4().hex}"
    link = CanLink(can.Bus(interface="virtual", channel=channel))
    other = can.Bus(interface="virtual", channel=channel)
    heard = []
    link.add_tap(lambda msg, d: heard.append(msg.arbitration_id) if d == "rx" else None)
    beats = []
    link.subscribe(0x701, lambda can_id, data, t: beats.append(bytes(data)))
    try:
        for can_id, data in [(0x701, b""), (0x081, b"\x00\x90\x11"), (0x581, b"\x60"),
                             (0x701, b"\x05")]:
            other.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
        deadline = time.monotonic() + 2.0
        while not beats and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        other.shutdown()
        link.close()
    assert heard == [0x701, 0x081, 0x581, 0x701]  # all recorded, byte-exact
    assert link.malformed_dropped == 3
    assert beats == [b"\x05"]  # the good heartbeat after them still handled
    assert link.handler_errors == 0
