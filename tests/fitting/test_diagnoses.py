"""A refused fit names the real condition in one line: a unit (scale) mistake with its ratio,
a mirrored set, the one bumped target (tested for every point of every shipped layout), or
more than one point off; no library warning reaches the user."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fitting_helpers import DEMO_MEASUREMENT, MECHANISM

from dockctl.host.cli import main
from dockctl.host.fitting import (FitError, FitOptions, Measurement, fit_measurement,
                                  load_measurement)
from dockctl.virtual_axes.tracker import TrackerConfig, write_measurement

GROUPS = {"reference": "reference_points", "mating": "mating_points",
          "moving": "moving_points"}


def _pose_given_layout(tmp: Path) -> Measurement:
    """The demo cell with the instrument frame given as a transform (no reference points),
    as the virtual tracker writes it (noise as stated)."""
    path = write_measurement(replace(TrackerConfig(), write_reference_points=False),
                             (500.19, 158.33, 1220.0, 1.5, 1.15, 2.3), tmp / "pose.yaml", 1)
    return load_measurement(path)


LAYOUTS = {"demo.yaml (5 reference, 8 mating, 8 moving)": lambda tmp: load_measurement(
    DEMO_MEASUREMENT), "instrument pose given (8 mating, 8 moving)": _pose_given_layout}


def _refusal(m: Measurement) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no library warning may reach the user
        try:
            fit_measurement(m, MECHANISM, FitOptions(trials=0))
        except FitError as err:
            assert "\n" not in str(err)
            return str(err)
    return "not refused"


def _with(m: Measurement, attr: str, index: int, **change) -> Measurement:
    points = getattr(m, attr)
    return replace(m, **{attr: points[:index] + (replace(points[index], **change),)
                         + points[index + 1:]})


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_a_1mm_bump_on_every_point_is_named(layout: str, tmp_path: Path) -> None:
    m = LAYOUTS[layout](tmp_path)
    wrong, tried = [], 0
    for group, attr in GROUPS.items():
        for i, p in enumerate(getattr(m, attr)):
            for axis in range(3):
                bumped = np.add(p.measured_mm, np.eye(3)[axis])
                message = _refusal(_with(m, attr, i, measured_mm=tuple(bumped)))
                tried += 1
                if not message.startswith(f"{group} point {p.name} is "):
                    wrong.append(f"{p.name} +{'xyz'[axis]}: {message}")
    print(f"{layout}: {tried - len(wrong)} of {tried} bumps named correctly")
    assert tried >= 48 and not wrong, wrong


def _scaled(m: Measurement, attr: str, factor: float, nominal: bool = False) -> Measurement:
    points = getattr(m, attr)
    key = "nominal_mm" if nominal else "measured_mm"
    return replace(m, **{attr: tuple(replace(p, **{key: tuple(np.multiply(getattr(p, key),
                                                                          factor))})
                                     for p in points)})


@pytest.mark.parametrize("group", sorted(GROUPS))
@pytest.mark.parametrize(("factor", "nominal", "words"), [
    (1e-3, False, "0.001 times the size of the nominal one: the measured coordinates look "
                  "like metres"),
    (1 / 25.4, False, "the measured coordinates look like inches"),
    (1e-3, True, "1000 times the size of the nominal one: the nominals look like metres"),
    (1 / 25.4, True, "the nominals look like inches"),
])
def test_unit_mistakes_are_named(group: str, factor: float, nominal: bool, words: str) -> None:
    m = load_measurement(DEMO_MEASUREMENT)
    message = _refusal(_scaled(m, GROUPS[group], factor, nominal))
    assert message.startswith(f"{group} points: the measured set is ") and words in message, \
        message


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_a_mirrored_set_is_named(group: str) -> None:
    m = load_measurement(DEMO_MEASUREMENT)
    attr = GROUPS[group]
    mirrored = tuple(replace(p, nominal_mm=(p.nominal_mm[0], -p.nominal_mm[1], p.nominal_mm[2]))
                     for p in getattr(m, attr))
    message = _refusal(replace(m, **{attr: mirrored}))
    assert message.startswith(f"{group} points: the measured set is the mirror image"), message


def test_two_bumped_points_are_not_blamed_on_one() -> None:
    m = load_measurement(DEMO_MEASUREMENT)
    for i in (0, 4):
        p = m.moving_points[i]
        m = _with(m, "moving_points", i, measured_mm=tuple(np.add(p.measured_mm, (1, 1, 0))))
    assert _refusal(m).startswith("moving points: more than one point is off"), _refusal(m)


def test_mirror_from_the_cli_is_one_line(tmp_path: Path, capsys) -> None:
    text = DEMO_MEASUREMENT.read_text(encoding="utf-8")
    path = tmp_path / "mirrored.yaml"
    path.write_text(text.replace("nominal_mm: [-1300.0, 186.1955,", "nominal_mm: [-1300.0, "
                                 "-186.1955,").replace("nominal_mm: [-1300.0, -186.1955, 107.5]\n"
                                                       "    measured_mm: [3399.525",
                                                       "nominal_mm: [-1300.0, 186.1955, 107.5]\n"
                                                       "    measured_mm: [3399.525"),
                    encoding="utf-8")
    code = main(["fit", str(path), "--trials", "2"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert "Warning" not in err
