"""Tracker point lists as tracker software writes them fit to the same result as the YAML of the
same points; every malformed or mismatched list is one line naming file, line and point."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from fitting_helpers import DEMO_MEASUREMENT, ROOT, fit_file

from dockctl.host.cli import main
from dockctl.host.errors import ConfigError
from dockctl.host.fitting import load_measurement

TRACKER = ROOT / "configs" / "measurements" / "demo-tracker.yaml"
EXPORT = ROOT / "configs" / "measurements" / "demo-tracker-export.csv"


def _same_fit(a_path: Path, b_path: Path, atol: float = 1e-9) -> None:
    a, b = fit_file(a_path), fit_file(b_path)
    for field in ("current_pose", "goal_pose", "contact_pose"):
        np.testing.assert_allclose(getattr(a, field).as_array(), getattr(b, field).as_array(),
                                   atol=atol, rtol=0)
    np.testing.assert_allclose([r.residual_mm for r in a.residuals()],
                               [r.residual_mm for r in b.residuals()], atol=atol, rtol=0)


def test_shipped_export_is_written_as_tracker_software_writes_it() -> None:
    data = EXPORT.read_bytes()
    assert data.startswith(b"\xef\xbb\xbf") and b"\r\n" in data and b"\r\n\r\n" in data
    assert b"//" in data and b"::Moving::S1," in data and b"X [mm]" in data


def test_shipped_export_fits_like_the_yaml_of_the_same_points() -> None:
    m = load_measurement(TRACKER)
    assert [p.name for p in m.moving_points] == [f"S{i}" for i in range(1, 9)]
    _same_fit(TRACKER, DEMO_MEASUREMENT)


def _export_lines() -> list[tuple[str, tuple[float, ...]]]:
    text = EXPORT.read_text(encoding="utf-8-sig")
    rows = [line.split(",") for line in text.splitlines()
            if line and not line.startswith(("//", "Point"))]
    return [(r[0], tuple(float(v) for v in r[1:])) for r in rows]


def _variant(tmp: Path, body: str, yaml_unit: str | None = None) -> Path:
    shutil.copy(TRACKER, tmp / "demo-tracker.yaml")
    (tmp / "demo-tracker-export.csv").write_text(body, encoding="utf-8", newline="")
    if yaml_unit is not None:
        path = tmp / "demo-tracker.yaml"
        path.write_text(path.read_text().replace(
            "demo-tracker-export.csv", f"{{file: demo-tracker-export.csv, unit: {yaml_unit}}}"))
    return tmp / "demo-tracker.yaml"


def _rows(sep: str, scale: float = 1.0, short: bool = False) -> str:
    out = []
    for name, xyz in _export_lines():
        shown = name.rsplit("::", 1)[-1] if short else name
        out.append(sep.join([shown, *(repr(v / scale) for v in xyz)]))
    return "\n".join(out) + "\n"


VARIANTS = {
    "metres in the header, TSV": lambda: ("name\tx (m)\ty (m)\tz (m)\n" + _rows("\t", 1000.0),
                                          None),
    "inches in a comment, whitespace": lambda: ("# units: inches\n" + _rows("   ", 25.4), None),
    "no header, unit in the YAML, semicolons": lambda: (_rows(";", short=True), "mm"),
    "x_mm header names, LF": lambda: ("point,x_mm,y_mm,z_mm\n" + _rows(","), None),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_export_forms_fit_alike(variant: str, tmp_path: Path) -> None:
    body, unit = VARIANTS[variant]()
    _same_fit(_variant(tmp_path, body, unit), DEMO_MEASUREMENT, atol=1e-6)


def _spoil(old: str, new: str):
    def make(tmp: Path) -> Path:
        text = EXPORT.read_text(encoding="utf-8")
        assert old in text
        return _variant(tmp, text.replace(old, new, 1))
    return make


REFUSED = {
    "unmatched name": (_spoil("DOCK-0413::Moving::S8,", "DOCK-0413::Moving::S9,"),
                       "demo-tracker.yaml:38: point S8 is not in"),
    "duplicate name": (_spoil("DOCK-0413::Moving::S8,", "DOCK-0413::Moving::S7,"),
                       "demo-tracker-export.csv:32: point DOCK-0413::Moving::S7 is listed "
                       "twice (first on line 31)"),
    "ambiguous short name": (_spoil("DOCK-0413::Moving::S8,", "Other::S7,"),
                             "point S7 matches more than one name"),
    "unit not stated": (_spoil("X [mm],Y [mm],Z [mm]", "X,Y,Z"), "the unit is not stated"),
    "two units": (_spoil("X [mm],Y [mm],Z [mm]", "X [m],Y [m],Z [m]\r\n// unit: mm"),
                  "the unit is stated twice"),
    "extra point": (_spoil("DOCK-0413::Moving::S8,", "DOCK-0413::Moving::S9,1,2,3\r\n"
                           "DOCK-0413::Moving::S8,"),
                    "demo-tracker-export.csv:32: point DOCK-0413::Moving::S9 matches no nominal"),
    "short row": (_spoil("DOCK-0413::Moving::S8,4333.0823,", "DOCK-0413::Moving::S8,"),
                  "demo-tracker-export.csv:32: expected name, x, y, z"),
    "text coordinate": (_spoil("DOCK-0413::Moving::S8,", "DOCK-0413::Moving::S8,abc,"),
                        "demo-tracker-export.csv:32: point DOCK-0413::Moving::S8: not a number"),
    "infinite coordinate": (_spoil("DOCK-0413::Moving::S8,", "DOCK-0413::Moving::S8,1e999,"),
                            "not a finite coordinate"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_bad_export_one_line(case: str, tmp_path: Path, capsys) -> None:
    make, words = REFUSED[case]
    path = make(tmp_path)
    with pytest.raises(ConfigError, match=None) as info:
        load_measurement(path)
    assert words in str(info.value) and "\n" not in str(info.value), str(info.value)
    code = main(["fit", str(path), "--trials", "2"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
