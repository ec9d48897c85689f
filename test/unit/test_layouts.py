"""The Foxglove and PlotJuggler layouts parse and name only topics and diagnostics keys the
suite publishes (the apps themselves are not on this machine)."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

CONFIG = Path(__file__).resolve().parents[2] / "config"
TOPICS = {"/motor/joint_state", "/estimator/speed", "/estimator/regression", "/diagnostics"}
KEYS = {"error", "excitation", "level"}


def test_foxglove_layout_names_suite_topics():
    layout = json.loads((CONFIG / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    paths = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    assert paths and {p.split(".")[0] for p in paths} <= TOPICS
    # every panel placed in the layout tree exists
    placed = re.findall(r'"([A-Za-z]+![a-z]+)"', json.dumps(layout["layout"]))
    assert set(placed) == set(panels)


def test_plotjuggler_layout_names_suite_series():
    root = ET.parse(CONFIG / "plotjuggler_layout.xml").getroot()
    curves = [c.get("name") for c in root.iter("curve")]
    assert len(curves) == 5
    for name in curves:
        if name.startswith("/diagnostics/"):
            # PlotJuggler's DiagnosticArray series: topic/hardware_id/status name/key
            assert name.startswith("/diagnostics/pmsm/speed_estimator: speed estimate/")
            assert name.rsplit("/", 1)[1] in KEYS
        else:
            assert any(name.startswith(t + "/") for t in TOPICS)
    topics = {t.get("name") for t in root.iter("topic")}
    assert topics <= TOPICS
