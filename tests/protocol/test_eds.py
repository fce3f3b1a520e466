"""The shipped EDS: up to date, loadable by python-canopen, consistent with constants and doc."""

from __future__ import annotations

from pathlib import Path

import canopen
import pytest

from dockctl import protocol
from dockctl.protocol import objects as od
from dockctl.protocol import pdo
from dockctl.protocol.eds import EDS_PATH, markdown_object_table, render
from dockctl.protocol.od_table import OBJECTS

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"

# every index the issue requires in the EDS
REQUIRED = [
    0x1000,
    0x1001,
    0x1016,
    0x1017,
    0x1018,
    0x1400,
    0x1600,
    0x1800,
    0x1A00,
    0x603F,
    0x6040,
    0x6041,
    0x605A,
    0x6007,
    0x6060,
    0x6061,
    0x6502,
    0x6064,
    0x606C,
    0x607A,
    0x607C,
    0x607D,
    0x6065,
    0x60F4,
    0x6081,
    0x6083,
    0x6084,
    0x6085,
    0x6098,
    0x6099,
    0x609A,
    0x60C1,
    0x60C2,
    0x60C4,
    0x608F,
    0x6091,
    0x6092,
]


@pytest.fixture(scope="module")
def dictionary() -> canopen.ObjectDictionary:
    return canopen.import_od(str(EDS_PATH), 5)


def test_shipped_eds_is_generated_from_the_table() -> None:
    assert EDS_PATH.read_text(encoding="utf-8") == render(), "run: python -m dockctl.protocol"


def test_eds_is_package_data() -> None:
    assert EDS_PATH.parent == Path(protocol.__file__).parent
    assert EDS_PATH == protocol.EDS_PATH


def test_required_objects_present(dictionary: canopen.ObjectDictionary) -> None:
    missing = [hex(i) for i in REQUIRED if i not in dictionary]
    assert not missing


def test_every_named_index_is_in_the_eds(dictionary: canopen.ObjectDictionary) -> None:
    names = {
        n: v
        for n, v in vars(od).items()
        if n.isupper()
        and isinstance(v, int)
        and 0x1000 <= v <= 0x6FFF
        and not n.startswith(("PDO_", "TRANSMISSION_", "DEVICE_TYPE_", "KYCT_", "REVISION_"))
        and not n.endswith("_BASE")
    }
    missing = [n for n, v in names.items() if v not in dictionary]
    assert not missing


def test_identity_and_device_type(dictionary: canopen.ObjectDictionary) -> None:
    assert dictionary[0x1000].default == 0x0004_0192
    assert dictionary[0x1018][1].default == od.KYCT_VENDOR_ID
    assert dictionary[0x6502].default == 0x61
    assert dictionary[0x1016][1].default == 0x7F << 16 | 250  # the host writes the same
    assert dictionary[0x605A].default == 2  # CiA 402 default: ramp, then SWITCH ON DISABLED
    assert dictionary[0x60C2][1].default == 10 and dictionary[0x60C2][2].default == -3  # 10 ms
    assert dictionary[0x1800][5].default == 10  # TPDO1 every 10 ms


def test_pdo_defaults_match_the_codecs(dictionary: canopen.ObjectDictionary) -> None:
    for mapping in (*pdo.RPDOS, *pdo.TPDOS):
        comm = dictionary[mapping.comm_index]
        assert comm[1].default == mapping.cob_id_value(5)
        assert comm[2].default == mapping.transmission_type
        table = dictionary[mapping.map_index]
        assert table[0].default == len(mapping.entries)
        bits = 0
        for sub, entry in enumerate(mapping.entries, start=1):
            assert table[sub].default == entry.mapping_value
            target = dictionary[entry.index]
            var = (
                target
                if entry.subindex == 0 and not hasattr(target, "subindices")
                else target[entry.subindex]
            )
            assert var.pdo_mappable, f"0x{entry.index:04X}:{entry.subindex} not mappable"
            assert len(var) == entry.bits
            bits += entry.bits
        assert bits <= 64


def test_codec_lengths_match_mappings() -> None:
    assert pdo.RPDO1_CONTROL.length == 3
    assert pdo.RPDO2_SETPOINT.length == 7
    assert pdo.RPDO3_TARGET.length == 8
    assert pdo.TPDO1_FEEDBACK.length == 8
    assert pdo.TPDO2_STATUS.length == 5
    assert pdo.TPDO3_DIAGNOSTICS.length == 8


def test_python_canopen_reads_the_pdo_maps_from_the_od(dictionary) -> None:
    network = canopen.Network()  # never connected: read(from_od) only subscribes
    node = canopen.RemoteNode(5, dictionary)
    network.add_node(node)
    node.tpdo.read(from_od=True)
    node.rpdo.read(from_od=True)
    assert node.tpdo[1].cob_id == 0x185 and node.tpdo[1].enabled
    assert [v.index for v in node.tpdo[1]] == [0x6064, 0x6041, 0x2011]
    assert [(v.index, v.subindex) for v in node.rpdo[2]] == [(0x60C1, 1), (0x2010, 1), (0x2010, 2)]
    assert not node.tpdo[3].enabled and not node.rpdo[4].enabled


def test_local_node_builds_from_the_eds(dictionary) -> None:
    local = canopen.LocalNode(5, dictionary)
    assert local.sdo[0x6041].raw == 0


def test_doc_object_table_is_current() -> None:
    text = DOC.read_text(encoding="utf-8")
    begin, end = "<!-- od-table:begin -->", "<!-- od-table:end -->"
    table = text[text.index(begin) + len(begin) : text.index(end)].strip()
    assert table == markdown_object_table()


def test_table_indices_are_unique() -> None:
    indices = [o.index for o in OBJECTS]
    assert len(indices) == len(set(indices))
    for obj in OBJECTS:
        subs = [s for s, _ in obj.entries]
        assert len(subs) == len(set(subs))


def test_python_canopen_exports_and_reimports_it(dictionary, tmp_path: Path) -> None:
    out = tmp_path / "export.eds"
    canopen.export_od(dictionary, str(out), "eds")
    again = canopen.import_od(str(out), 5)
    assert [o.index for o in again.values()] == [o.index for o in dictionary.values()]
    assert again[0x1A00][1].default == dictionary[0x1A00][1].default


def test_cia306_layout_strict_configparser_and_comments_section() -> None:
    """CiA 306: the file starts with [FileInfo] (no comment lines glued onto it); the file's
    comments sit in [Comments] with Lines=N; configparser in strict mode parses it (no
    duplicate sections or keys) and python-canopen loads it."""
    import configparser

    text = EDS_PATH.read_text(encoding="utf-8")
    assert text.startswith("[FileInfo]\n")
    parser = configparser.ConfigParser(strict=True, interpolation=None)
    parser.optionxform = str  # keep the case of the keys
    parser.read_string(text)
    comments = parser["Comments"]
    lines = int(comments["Lines"])
    assert lines >= 1 and all(f"Line{n}" in comments for n in range(1, lines + 1))
    assert set(comments) == {"Lines", *(f"Line{n}" for n in range(1, lines + 1))}
    assert parser["FileInfo"]["FileName"] == "kyct_drive.eds"
    assert canopen.import_od(str(EDS_PATH), 1)[0x1018][2].default == 125
