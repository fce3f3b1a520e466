"""Mechanism and scenario files: the shipped ones load, every kind of bad input is one clear error."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dockctl.host.planning.paper_frame import Frame, ours_to_paper
from dockctl.host.errors import ConfigError
from dockctl.host.planning import Axis, load_mechanism, load_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

MECH_TEXT = (CONFIGS / "mechanism.yaml").read_text(encoding="utf-8")


def test_default_mechanism(mech) -> None:
    assert mech.support_x_mm == (-1150.0, 1150.0)
    assert mech.half_span_mm == 1150.0
    z = mech.zero_pose
    assert (z.x_mm, z.y_mm, z.z_mm, z.yaw_deg, z.pitch_deg, z.roll_deg) == (
        478,
        143,
        1215,
        0,
        0,
        0,
    )
    lim = mech.limits_array()
    assert lim[0].tolist() == [100, 50, 50, 10, 100, 50, 50, 10]
    assert set(lim[1]) == {20.0} and set(lim[2]) == {11.0} and set(lim[3]) == {9.0}
    assert [j.axis for j in mech.joints[:4]] == [Axis.X, Axis.Y, Axis.Z, Axis.ROLL]
    assert mech.joints[3].unit == "deg" and mech.joints[6].unit == "mm"
    assert mech.limits_dict()["J4"]["max_jerk_deg_s3"] == 9.0


def test_paper_model_mechanism(paper_mech, paper) -> None:
    assert paper_mech.limits_array()[0].tolist() == [100, 200, 100, 20, 100, 200, 100, 20]
    mid = (paper.start_pose.as_array() + paper.goal_pose.as_array()) / 2
    assert paper_mech.zero_pose.as_array() == pytest.approx(mid, abs=1e-9)


def _write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _one_line_error(path: Path, loader=load_mechanism) -> str:
    with pytest.raises(ConfigError) as info:
        loader(path)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_unknown_key_names_key_and_line(tmp_path: Path) -> None:
    text = MECH_TEXT.replace("max_jerk_mm_s3: 9.0}", "max_jerk_mm_s3: 9.0, max_jrek_mm_s3: 1}", 1)
    message = _one_line_error(_write(tmp_path, text))
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "max_jrek" in t)
    assert "max_jrek_mm_s3" in message and "unknown key" in message
    assert f"m.yaml:{line}:" in message and "joints[0]" in message


def test_unknown_top_level_key(tmp_path: Path) -> None:
    message = _one_line_error(_write(tmp_path, MECH_TEXT + "colour: red\n"))
    assert "colour" in message and "unknown key" in message


def test_nan_is_refused(tmp_path: Path) -> None:
    text = MECH_TEXT.replace("x_mm: 478.0", "x_mm: .nan")
    message = _one_line_error(_write(tmp_path, text))
    assert "zero_pose.x_mm" in message and "finite" in message


def test_out_of_bounds_value(tmp_path: Path) -> None:
    text = MECH_TEXT.replace("max_velocity_mm_s: 20.0", "max_velocity_mm_s: -20.0", 1)
    message = _one_line_error(_write(tmp_path, text))
    assert "max_velocity_mm_s" in message and "above 0" in message


def test_roll_joint_in_mm_is_refused(tmp_path: Path) -> None:
    text = MECH_TEXT.replace("half_stroke_deg: 10.0", "half_stroke_mm: 10.0", 1)
    message = _one_line_error(_write(tmp_path, text))
    assert "joints[3]" in message and ("half_stroke" in message)


def test_missing_file(tmp_path: Path) -> None:
    message = _one_line_error(tmp_path / "absent.yaml")
    assert "absent.yaml" in message and "no such file" in message


def test_malformed_yaml(tmp_path: Path) -> None:
    message = _one_line_error(_write(tmp_path, "name: [unclosed\nzero_pose: {\n"))
    assert "malformed YAML" in message and "m.yaml:" in message


def test_duplicate_key(tmp_path: Path) -> None:
    message = _one_line_error(_write(tmp_path, MECH_TEXT + "name: again\n"))
    assert "duplicate key 'name'" in message


def test_missing_key(tmp_path: Path) -> None:
    text = MECH_TEXT.replace("  roll_deg: 0.0\n", "")
    message = _one_line_error(_write(tmp_path, text))
    assert "missing key 'roll_deg'" in message


def test_wrong_joint_count(tmp_path: Path) -> None:
    lines = [t for t in MECH_TEXT.splitlines() if "name: J8" not in t]
    message = _one_line_error(_write(tmp_path, "\n".join(lines) + "\n"))
    assert "expected 8 joints" in message


def test_scenarios_load(paper, demo) -> None:
    # paper.yaml is written in the paper's frame (lateral first, pitch up): ours swaps x/y, -β
    assert paper.frame is Frame.PAPER and demo.frame is Frame.OURS
    assert paper.start_pose.as_array().tolist() == [158.33, 500.19, 1220.0, 1.91, -1.15, 2.3]
    assert paper.goal_pose.as_array().tolist() == [128.25, 455.40, 1210.0, 0.31, -6.10, 7.9]
    assert paper.mechanism_path is None
    assert demo.mechanism_path == (CONFIGS / "mechanism.yaml").resolve()
    # demo keeps the paper's printed translations, read in our frame
    printed_start = ours_to_paper(paper.start_pose.as_array())
    printed_goal = ours_to_paper(paper.goal_pose.as_array())
    assert demo.start_pose.as_array()[:3].tolist() == printed_start[:3].tolist()
    assert demo.goal_pose.as_array()[:3].tolist() == printed_goal[:3].tolist()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("start_pose: [1, 2, 3]\ngoal_pose: [1, 2, 3, 4, 5, 6]\n", "expected 6 numbers"),
        ("start_pose: [1, 2, 3, 4, 5, .nan]\ngoal_pose: [1, 2, 3, 4, 5, 6]\n", "finite"),
        ("start_pose: [1, 2, 3, 4, 5, x]\ngoal_pose: [1, 2, 3, 4, 5, 6]\n", "expected numbers"),
        ("start_pose: [1, 2, 3, 4, 5, 6]\n", "missing key 'goal_pose'"),
        (
            "start_pose: [1, 2, 3, 4, 5, 6]\ngoal_pose: [1, 2, 3, 4, 5, 6]\nspeed: 3\n",
            "unknown key",
        ),
        (
            "start_pose: [1, 2, 3, 4, 5, 6]\ngoal_pose: [1, 2, 3, 4, 5, 6]\nmechanism: nope.yaml\n",
            "not found",
        ),
        ("- 1\n- 2\n", "expected a mapping"),
    ],
)
def test_scenario_errors(tmp_path: Path, text: str, expected: str) -> None:
    message = _one_line_error(_write(tmp_path, text, "s.yaml"), load_scenario)
    assert expected in message


def test_empty_file(tmp_path: Path) -> None:
    assert "empty" in _one_line_error(_write(tmp_path, "# nothing\n"))


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.text(max_size=200))
def test_arbitrary_text_gives_only_config_errors(tmp_path: Path, text: str) -> None:
    path = _write(tmp_path, text, "fuzz.yaml")
    for loader in (load_mechanism, load_scenario):
        try:
            loader(path)
        except ConfigError as err:
            assert "\n" not in str(err)


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.integers(0, len(MECH_TEXT) - 1), st.sampled_from(["", "x", ":", "-", " ", "\n", "[", "1e"])
)
def test_mutated_mechanism_loads_or_fails_cleanly(tmp_path: Path, pos: int, insert: str) -> None:
    path = _write(tmp_path, MECH_TEXT[:pos] + insert + MECH_TEXT[pos + 1 :])
    try:
        load_mechanism(path)
    except ConfigError as err:
        assert "\n" not in str(err)
