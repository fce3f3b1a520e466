"""dockctl replay / compare on synthetic recordings with known numbers."""

from __future__ import annotations

import json
import time
from pathlib import Path

import can
import numpy as np
import pytest
from recording_helpers import OFFSET, RATE_HZ, SINE_AMPLITUDE_MM, SINE_JOINT, error_at, setpoint_at

from dockctl.host.cli import main
from dockctl.host.recording import JOINT_FIELDS


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _expected_error(duration_s: float, lo_s: float = 0.0, hi_s: float | None = None) -> np.ndarray:
    n = round(duration_s * RATE_HZ)
    m = np.arange(n + 1) / RATE_HZ
    hi_s = duration_s if hi_s is None else hi_s
    m = m[(m >= lo_s - 1e-12) & (m <= hi_s + 1e-12)]
    return np.array([error_at(t, duration_s) for t in m])


def test_replay_summary_numbers(synthetic, capsys) -> None:
    path = synthetic(duration_s=4.0)
    code, out, err = _run(capsys, "replay", str(path), "--json")
    assert code == 0 and err == ""
    r = json.loads(out)
    assert r["duration_s"] == pytest.approx(4.0)
    assert r["salvaged"] is False
    assert r["channels"]["/joints/setpoint"] == 1001 and r["channels"]["/can/frames"] == 2002
    expected = _expected_error(4.0)
    assert r["tracking"]["samples"] == len(expected)
    for j, field in enumerate(JOINT_FIELDS):
        stats = r["tracking"]["error"][field]
        assert stats["max_abs"] == pytest.approx(np.max(np.abs(expected[:, j])), abs=1e-9)
        assert stats["rms"] == pytest.approx(np.sqrt(np.mean(expected[:, j] ** 2)), abs=1e-9)
    j3 = r["tracking"]["error"][JOINT_FIELDS[SINE_JOINT]]
    assert j3["max_abs"] == pytest.approx(SINE_AMPLITUDE_MM, abs=1e-9)
    assert j3["rms"] == pytest.approx(SINE_AMPLITUDE_MM / np.sqrt(2), rel=2e-3)
    assert r["tracking"]["error"]["J1_mm"]["max_abs"] == pytest.approx(OFFSET[0])
    assert [e["reason"] for e in r["events"]] == ["enabled", "motion started", "motion finished"]
    assert r["events"][-1]["t_s"] == pytest.approx(4.0)
    assert r["final_feedback"]["J1_mm"] == pytest.approx(setpoint_at(4.0)[0] - OFFSET[0])
    assert r["metadata"]["verb"] == "dock"


def test_replay_text_summary(synthetic, capsys) -> None:
    code, out, _ = _run(capsys, "replay", str(synthetic(duration_s=1.0)))
    assert code == 0
    assert "duration 1.000 s" in out and "/joints/feedback" in out
    assert "J3" in out and "motion started" in out and "(state=enabled)" in out
    assert "SALVAGED" not in out


def test_replay_window(synthetic, capsys) -> None:
    path = synthetic(duration_s=4.0)
    code, out, _ = _run(capsys, "replay", str(path), "--json", "--start-s", "1", "--end-s", "2")
    r = json.loads(out)
    expected = _expected_error(4.0, 1.0, 2.0)
    assert r["window_s"] == [1.0, 2.0]
    assert r["tracking"]["samples"] == len(expected) == 251
    j = SINE_JOINT
    assert r["tracking"]["error"][JOINT_FIELDS[j]]["rms"] == pytest.approx(
        np.sqrt(np.mean(expected[:, j] ** 2)), abs=1e-9
    )
    assert r["events"] == []  # the events are at 0 s and 4 s
    code, _, err = _run(capsys, "replay", str(path), "--start-s", "9")
    assert code == 2 and "beyond the recording's duration" in err and err.count("\n") == 1
    code, _, err = _run(capsys, "replay", str(path), "--start-s", "2", "--end-s", "1")
    assert code == 2 and "--end-s 1.0 must be greater than --start-s 2.0" in err


def test_replay_of_a_truncated_file_says_what_it_salvaged(synthetic, capsys, tmp_path) -> None:
    path = synthetic(duration_s=2.0, chunk_size_bytes=2048)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    code, out, _ = _run(capsys, "replay", str(cut))
    assert code == 0 and "SALVAGED" in out and "ends inside a record" in out
    r = json.loads(_run(capsys, "replay", str(cut), "--json")[1])
    assert r["salvaged"] and 0 < r["messages_read"] and r["bytes_read"] < r["size_bytes"]


def test_plot_writes_a_png(synthetic, capsys, tmp_path: Path) -> None:
    out_png = tmp_path / "plots" / "tracking.png"
    code, out, _ = _run(capsys, "replay", str(synthetic(duration_s=1.0)), "--plot", str(out_png))
    assert code == 0 and f"plot: {out_png}" in out
    data = out_png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_compare_two_runs(synthetic, capsys) -> None:
    a = synthetic("a.mcap", duration_s=2.0)
    b = synthetic("b.mcap", duration_s=2.0, speed=1.01, extra_event="following error J3")
    code, out, _ = _run(capsys, "compare", str(a), str(b), "--json")
    assert code == 0
    r = json.loads(out)
    n = round(2.0 * RATE_HZ)
    m = np.arange(n + 1) / RATE_HZ
    fb_a = np.array(
        [[s - e for s, e in zip(setpoint_at(t), error_at(t, 2.0), strict=True)] for t in m]
    )
    diff = fb_a - 1.01 * fb_a
    assert r["common_samples"] == n + 1
    for j, field in enumerate(JOINT_FIELDS):
        stats = r["feedback_difference"][field]
        assert stats["max_abs"] == pytest.approx(np.max(np.abs(diff[:, j])), abs=1e-9)
        assert stats["rms"] == pytest.approx(np.sqrt(np.mean(diff[:, j] ** 2)), abs=1e-9)
    assert r["final_feedback"]["b_minus_a"]["J1_mm"] == pytest.approx(0.01 * fb_a[-1, 0])
    assert r["events_only_in_a"] == []
    assert r["events_only_in_b"] == [
        {"kind": "estop", "state": None, "reason": "following error J3", "joint": "J3", "count": 1}
    ]
    assert r["duration_s"]["b_minus_a"] == pytest.approx(0.0)
    code, text, _ = _run(capsys, "compare", str(a), str(b))
    assert code == 0 and "only in B (1)" in text and "following error J3" in text


def test_compare_same_run_is_zero(synthetic, capsys) -> None:
    a = synthetic("a.mcap", duration_s=0.5)
    r = json.loads(_run(capsys, "compare", str(a), str(a), "--json")[1])
    assert all(s["max_abs"] == 0.0 for s in r["feedback_difference"].values())
    assert r["events_only_in_a"] == r["events_only_in_b"] == []


def test_can_replay_sends_tx_frames_with_scaled_timing(synthetic, capsys, virtual_channel) -> None:
    path = synthetic(duration_s=0.4)  # 101 tx frames 4 ms apart (0.4 s) and 101 rx frames
    rx_bus = can.Bus(interface="virtual", channel=virtual_channel, receive_own_messages=False)
    try:
        t0 = time.monotonic()
        code, out, err = _run(
            capsys,
            "replay",
            str(path),
            "--can",
            "--rate",
            "2",
            "--interface",
            "virtual",
            "--channel",
            virtual_channel,
        )
        elapsed_s = time.monotonic() - t0
        assert code == 0, err
        got = []
        while (msg := rx_bus.recv(timeout=0.2)) is not None:
            got.append(msg)
    finally:
        rx_bus.shutdown()
    assert "sent 101 tx frames" in out
    assert [m.arbitration_id for m in got] == [0x201] * 101  # tx only, rx frames not replayed
    assert [int.from_bytes(m.data, "little") for m in got] == list(range(101))
    assert all(m.dlc == 4 and not m.is_extended_id for m in got)
    span_s = got[-1].timestamp - got[0].timestamp
    assert 0.15 <= span_s <= 0.6, span_s  # 0.4 s recorded at rate 2 = 0.2 s
    assert elapsed_s < 5.0


def test_can_replay_bad_bus_is_exit_4(synthetic, capsys) -> None:
    path = synthetic(duration_s=0.1)
    code, _, err = _run(capsys, "replay", str(path), "--can", "--interface", "no_such_interface")
    assert code == 4 and "cannot open CAN bus" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["replay", "{missing}"], "No such file"),
        (["replay", "{notmcap}"], "not an MCAP file"),
        (["replay", "{good}", "--execute", "--rate", "2"], "rate must be ≤ 1"),
        (["compare", "{good}", "{missing}"], "No such file"),
    ],
)
def test_error_paths_are_one_line_exit_2(synthetic, capsys, tmp_path, argv, message) -> None:
    paths = {
        "missing": str(tmp_path / "missing.mcap"),
        "notmcap": str(tmp_path / "notes.txt"),
        "good": str(synthetic(duration_s=0.1)),
    }
    (tmp_path / "notes.txt").write_text("hello\n")
    code, out, err = _run(capsys, *[a.format(**paths) for a in argv])
    assert code == 2 and out == ""
    assert message in err and err.count("\n") == 1 and err.startswith("dockctl ")
    if "--rate" in argv:
        assert "--rate 2" in err


@pytest.mark.parametrize("rate", ["0", "-1", "nan", "fast"])
def test_bad_rate_is_refused_by_the_parser(synthetic, capsys, rate) -> None:
    with pytest.raises(SystemExit) as info:
        main(["replay", str(synthetic(duration_s=0.1)), "--rate", rate])
    assert info.value.code == 2
    assert "--rate" in capsys.readouterr().err


def test_execute_and_can_are_exclusive(synthetic, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["replay", str(synthetic(duration_s=0.1)), "--execute", "--can"])
    assert "not allowed with" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--rate", "0.5"], "--rate applies only to --can, --execute or --live"),
        (["--interface", "virtual"], "--interface apply only to --can or --execute"),
        (["--port", "43200"], "--port apply only to --can or --execute"),
    ],
)
def test_options_that_would_be_ignored_are_refused(synthetic, capsys, extra, message) -> None:
    code, _, err = _run(capsys, "replay", str(synthetic(duration_s=0.1)), *extra)
    assert code == 2 and message in err


def test_recorded_profile_for_execute(synthetic) -> None:
    from dockctl.host.recording import read_recording
    from dockctl.host.recording.analysis import recorded_profile

    rec = read_recording(synthetic(duration_s=1.0))
    t_s, positions = recorded_profile(rec)
    assert t_s[0] == 0.0 and np.all(np.diff(t_s) > 0) and len(t_s) == 251
    assert np.allclose(positions[-1], setpoint_at(1.0))
    t_s, positions = recorded_profile(rec, start_s=0.5)
    assert t_s[0] == 0.0 and np.allclose(positions[0], setpoint_at(0.5))
