"""A joint's hold read by SDO, for a drive whose TPDO1 cannot be believed.

When the bus integrity watch has seen a second producer of a node's TPDO1 (frames forged
ahead of the drive's own), the frames on that COB-ID mix two sources and their spread says
nothing about the joint. The drive's own answers to SDO uploads of position actual (0x6064)
and statusword (0x6041) are a request/response exchange the forger does not take part in, so
the hold of that joint is judged on them: the same verdicts as :mod:`.hold`, over the same
window, read one upload pair at a time. The samples are stamped when the answer was handled
(an SDO answer carries no period counter), so the speed of a NOT HELD verdict is approximate;
the spread of positions, which decides the verdict, is exact.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import canopen
from dockctl.host.executor.hold import HoldSample, HoldVerdict, HoldWatch, classify_hold
from dockctl.protocol import objects as od

logger = logging.getLogger(__name__)

#: pause between two upload pairs
POLL_S = 0.02


def sdo_hold(drive, node, watch: HoldWatch) -> HoldVerdict:
    """Judge ``drive`` (a RemoteDrive) on SDO uploads for ``watch.window_s`` of host time.

    Returns:
        The verdict, marked as read by SDO; NOT VERIFIED when fewer than two answers came.
    """
    samples: list[HoldSample] = []
    started = time.monotonic()
    while (now := time.monotonic()) - started <= watch.window_s:
        try:
            counts = int(node.sdo[od.POSITION_ACTUAL_VALUE].raw)
            word = int(node.sdo[od.STATUSWORD].raw)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            logger.warning("%s: SDO read for the hold check failed: %s", drive.joint, err)
            break
        samples.append(HoldSample(now - started, drive.scaling.from_counts(counts), word))
        time.sleep(POLL_S)
    verdict = classify_hold(watch.joint, watch.unit, samples, watch.still, watch.lift)
    return dataclasses.replace(verdict, by="SDO")
