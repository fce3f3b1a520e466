"""One pose vocabulary (x_mm … roll_deg): derived from one table, and a file that still spells a
pose key the former way (alpha_deg, beta_deg, gamma_deg) is refused with one line naming the key
now, exit 2, before anything is written or moves."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.errors import ConfigError, InputError
from dockctl.host.planning import load_mechanism
from dockctl.host.planning.output import FORMAT_VERSION, load_plan
from dockctl.host.planning.pose import POSE_FIELDS as HOST_POSE_FIELDS
from dockctl.host.planning.pose import Pose
from dockctl.host.recording import channels
from dockctl.protocol.joints import POSE_AXES, POSE_FIELDS, POSE_TABLE, RENAMED_POSE_KEYS

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "configs" / "scenarios" / "demo.yaml"
MECH_TEXT = (ROOT / "configs" / "mechanism.yaml").read_text(encoding="utf-8")
SMALL = ["--population", "8", "--iterations", "2", "--t-max-s", "60"]
NEW_KEYS = ("x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg", "roll_deg")


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    """Only host's own verbs: these tests must not depend on other packages' plugins."""
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


def test_one_table_everything_derives_from() -> None:
    assert POSE_FIELDS == NEW_KEYS
    assert tuple(f.name for f in POSE_TABLE) == POSE_FIELDS
    assert POSE_AXES == ("x", "y", "z", "yaw", "pitch", "roll")
    assert HOST_POSE_FIELDS is POSE_FIELDS
    assert tuple(f.name for f in dataclasses.fields(Pose)) == POSE_FIELDS
    assert RENAMED_POSE_KEYS == {"alpha_deg": "yaw_deg", "beta_deg": "pitch_deg",
                                 "gamma_deg": "roll_deg"}
    pose_schema = channels.POSE_SCHEMA["properties"]
    assert [k for k in pose_schema if k not in ("host_time_s", "residual_mm")] == list(NEW_KEYS)


@pytest.mark.parametrize(("old", "new"), sorted(RENAMED_POSE_KEYS.items()))
def test_old_zero_pose_key_names_the_new_one(tmp_path: Path, old: str, new: str) -> None:
    path = tmp_path / "old-mechanism.yaml"
    path.write_text(MECH_TEXT.replace(f"  {new}:", f"  {old}:"), encoding="utf-8")
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1) if t.startswith(f"  {old}:"))
    with pytest.raises(ConfigError) as info:
        load_mechanism(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}:{line}: zero_pose.{old}: '{old}' is now '{new}'")


def test_old_zero_pose_exit_2_one_line_nothing_written(tmp_path: Path, capsys) -> None:
    mech = tmp_path / "old-mechanism.yaml"
    mech.write_text(MECH_TEXT.replace("  yaw_deg:", "  alpha_deg:"), encoding="utf-8")
    out = tmp_path / "out"
    code = main(["plan", "--scenario", str(DEMO), "--mechanism", str(mech), "--out", str(out),
                 *SMALL])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "'alpha_deg' is now 'yaw_deg'" in err[0], err
    assert not out.exists()


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("vocab") / "demo"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dockctl.host.cli, "entry_points", lambda group: [])
        assert main(["plan", "--scenario", str(DEMO), "--out", str(out), "--seed", "1",
                     *SMALL]) == 0
    return out


def _as_version_1(plan_dir: Path) -> None:
    """Rewrite plan.json the way a plan of format_version 1 spelled its poses."""
    path = plan_dir / "plan.json"
    doc = json.loads(path.read_text())
    doc["format_version"] = 1
    for key in ("start_pose", "goal_pose"):
        doc[key] = {({v: k for k, v in RENAMED_POSE_KEYS.items()}).get(k, k): v
                    for k, v in doc[key].items()}
    path.write_text(json.dumps(doc))


def test_plan_json_speaks_the_vocabulary(planned: Path) -> None:
    doc = json.loads((planned / "plan.json").read_text())
    assert doc["format_version"] == FORMAT_VERSION == 2
    assert tuple(doc["start_pose"]) == NEW_KEYS and tuple(doc["goal_pose"]) == NEW_KEYS
    header = (planned / "pareto.csv").read_text().splitlines()[0].split(",")
    assert {"s0_yaw", "s0_pitch", "s0_roll"} <= set(header)
    assert not [c for c in header if c.endswith(("_alpha", "_beta", "_gamma"))]


def test_old_plan_json_names_the_new_key(planned: Path, tmp_path: Path, capsys) -> None:
    old = tmp_path / "old"
    old.mkdir()
    for name in ("plan.json", "profile.csv"):
        (old / name).write_bytes((planned / name).read_bytes())
    _as_version_1(old)
    with pytest.raises(InputError) as info:
        load_plan(old)
    assert str(info.value) == (f"{old / 'plan.json'}: start_pose: 'alpha_deg' is now 'yaw_deg' "
                               f"(pose keys: {', '.join(NEW_KEYS)}; docs/kinematics.md)")
    code = main(["dock", "--plan", str(old)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "'alpha_deg' is now 'yaw_deg'" in err[0], err


def test_plan_json_with_a_pose_key_missing(planned: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("plan.json", "profile.csv"):
        (bad / name).write_bytes((planned / name).read_bytes())
    doc = json.loads((bad / "plan.json").read_text())
    del doc["goal_pose"]["pitch_deg"]
    (bad / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"goal_pose\.pitch_deg: expected a finite number"):
        load_plan(bad)
