"""``replay --plot``: lines break where there are no samples; the file name and its suffix."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dockctl.host.cli import main
from dockctl.host.recording.plot import gapped


def test_gapped_breaks_the_line_between_streams() -> None:
    t = np.concatenate([np.arange(0, 1, 0.004), 3.0 + np.arange(0, 1, 0.004)])  # 2 s pause
    y = np.column_stack([t, 2 * t])
    tg, yg = gapped(t, y)
    assert len(tg) == len(t) + 1 and np.isnan(tg[250]) and np.isnan(yg[250]).all()
    assert np.array_equal(tg[~np.isnan(tg)], t) and np.array_equal(yg[~np.isnan(tg)], y)
    t1, y1 = gapped(t[:250], y[:250, 0])  # one stream: unchanged
    assert np.array_equal(t1, t[:250]) and np.array_equal(y1, y[:250, 0])


def test_plot_without_suffix_gets_png_and_prints_it(synthetic, tmp_path: Path, capsys) -> None:
    path = synthetic(duration_s=0.4)
    assert main(["replay", str(path), "--plot", str(tmp_path / "tracking")]) == 0
    out = capsys.readouterr().out
    assert f"plot: {tmp_path / 'tracking.png'}" in out
    assert (tmp_path / "tracking.png").read_bytes()[:4] == b"\x89PNG"


def test_plot_with_an_unknown_suffix_is_one_line_exit_2(synthetic, tmp_path: Path,
                                                        capsys) -> None:
    path = synthetic(duration_s=0.2)
    assert main(["replay", str(path), "--plot", str(tmp_path / "x.xyz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown image format '.xyz'" in err[0]
    assert not (tmp_path / "x.xyz").exists()
