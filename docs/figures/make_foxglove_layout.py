"""Write docs/foxglove-layout.json with foxglove-sdk's layout classes (``foxglove.layouts``).

Run: ``.venv/bin/python docs/figures/make_foxglove_layout.py``. The layout: the 3D scene
(``/scene``, frames from ``/tf``, following the segment), setpoint against feedback for the
lift joints J3/J7 and the feed joints J1/J5, the tracking error (``/joints/setpoint`` −
``/joints/feedback`` as the difference of their series), the stream margin, and the event log
(``/log``).
"""

from __future__ import annotations

from pathlib import Path

import foxglove.layouts as fl

OUT = Path(__file__).resolve().parents[1] / "foxglove-layout.json"


def _joints_plot(title: str, joints: tuple[str, ...]) -> fl.PlotPanel:
    series = []
    for joint in joints:
        series.append(fl.PlotSeries(value=f"/joints/setpoint.{joint}", label=f"{joint} setpoint"))
        series.append(fl.PlotSeries(value=f"/joints/feedback.{joint}", label=f"{joint} feedback"))
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=series))


def layout() -> fl.Layout:
    """The dockctl layout."""
    scene = fl.ThreeDeePanel(
        title="segment and stages",
        config=fl.ThreeDeeConfig(
            follow_tf="segment",
            topics={"/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        ),
    )
    error = fl.PlotPanel(
        title="tracking: pose residual and stream margin",
        config=fl.PlotConfig(paths=[
            fl.PlotSeries(value="/pose/feedback.residual_mm", label="FK residual (mm)"),
            fl.PlotSeries(value="/stream/health.stream_margin_s", label="stream margin (s)"),
        ]),
    )
    log = fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render="/log"))
    plots = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=_joints_plot("lift J3/J7 (mm)", ("J3_mm", "J7_mm"))),
        fl.SplitItem(content=_joints_plot("feed J1/J5 (mm)", ("J1_mm", "J5_mm"))),
        fl.SplitItem(content=error),
    ])
    left = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=scene), fl.SplitItem(proportion=1, content=log),
    ])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=left), fl.SplitItem(proportion=1, content=plots),
    ]))


if __name__ == "__main__":
    OUT.write_text(layout().to_json() + "\n", encoding="utf-8")
    print(OUT)
