"""hypothesis strategies for every protocol message (valid by construction)."""

from __future__ import annotations

from hypothesis import strategies as st

from dockctl import protocol as p
from dockctl.protocol.cia402 import STATE_BITS_MASK
from dockctl.protocol.sdo import SdoRequestKind, SdoResponseKind

node_ids = st.integers(1, 127)
u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFF_FFFF)
i32 = st.integers(-(2**31), 2**31 - 1)
statuswords = st.builds(
    lambda state, extra: p.statusword_for(state, extra & ~STATE_BITS_MASK & 0xFFFF),
    st.sampled_from(p.State),
    u16,
)
expedited = st.binary(min_size=1, max_size=4)
#: EMCY / 0x603F codes: this drive's, or any u16 (a code it does not define decodes as the int)
emcy_codes = st.sampled_from(p.EmcyCode) | u16


def _sdo_request(
    node_id: int, kind: SdoRequestKind, index: int, sub: int, data: bytes, code: int
) -> p.SdoRequest:
    if kind is SdoRequestKind.DOWNLOAD:
        return p.SdoRequest(node_id, kind, index, sub, data)
    if kind is SdoRequestKind.UPLOAD:
        return p.SdoRequest(node_id, kind, index, sub)
    return p.SdoRequest(node_id, kind, index, sub, b"", code)


def _sdo_response(
    node_id: int, kind: SdoResponseKind, index: int, sub: int, data: bytes, code: int
) -> p.SdoResponse:
    if kind is SdoResponseKind.UPLOAD:
        return p.SdoResponse(node_id, kind, index, sub, data)
    if kind is SdoResponseKind.DOWNLOAD_ACK:
        return p.SdoResponse(node_id, kind, index, sub)
    return p.SdoResponse(node_id, kind, index, sub, b"", code)


MESSAGES = {
    p.NmtCommand: st.builds(
        p.NmtCommand, st.sampled_from(p.NmtCommandSpecifier), st.integers(0, 127)
    ),
    p.Sync: st.builds(p.Sync, st.none() | st.integers(1, 240)),
    p.Heartbeat: st.builds(p.Heartbeat, node_ids, st.sampled_from(p.NmtState)),
    p.Emcy: st.builds(p.Emcy, node_ids, emcy_codes, u8, statuswords, u16, u8),
    p.ControlPdo: st.builds(p.ControlPdo, node_ids, u16, st.sampled_from(p.OpMode)),
    p.SetpointPdo: st.builds(
        p.SetpointPdo,
        node_ids,
        i32,
        u16,
        st.sampled_from([p.SetpointFlags.NONE, p.SetpointFlags.END]),
    ),
    p.TargetPdo: st.builds(p.TargetPdo, node_ids, i32, u32),
    p.FeedbackPdo: st.builds(p.FeedbackPdo, node_ids, i32, statuswords, u16),
    p.StatusPdo: st.builds(
        p.StatusPdo, node_ids, statuswords, st.sampled_from(p.OpMode), emcy_codes
    ),
    p.DiagnosticsPdo: st.builds(p.DiagnosticsPdo, node_ids, i32, i32),
    p.SdoRequest: st.builds(
        _sdo_request, node_ids, st.sampled_from(SdoRequestKind), u16, u8, expedited, u32
    ),
    p.SdoResponse: st.builds(
        _sdo_response, node_ids, st.sampled_from(SdoResponseKind), u16, u8, expedited, u32
    ),
}

messages = st.one_of(*MESSAGES.values())
