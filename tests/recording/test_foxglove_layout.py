"""docs/foxglove-layout.json: written by its generator (foxglove-sdk's layout classes), and
every topic and field it plots is one the recording writes."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

from dockctl.host.recording.channels import channel_schemas

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "docs" / "foxglove-layout.json"


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_foxglove_layout", ROOT / "docs" / "figures" / "make_foxglove_layout.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_layout_file_is_the_generators_output() -> None:
    assert LAYOUT.read_text(encoding="utf-8") == _generator().layout().to_json() + "\n"


def test_layout_uses_only_recorded_topics_and_fields() -> None:
    text = LAYOUT.read_text(encoding="utf-8")
    specs = channel_schemas()
    panels = re.findall(r'"panelType":"(\w+)"', text)
    assert {"ThreeDee", "Plot", "Log"} <= set(panels)
    for topic, field in re.findall(r'"value":"(/[\w/]+)\.(\w+)"', text):
        assert topic in specs, topic
        assert field in json.loads(specs[topic].schema_data)["properties"], f"{topic}.{field}"
    assert '"topicToRender":"/log"' in text and '"/scene":{"visible":true}' in text
