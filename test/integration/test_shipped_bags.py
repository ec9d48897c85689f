"""speed_validate on each shipped bag reproduces bags/results.json (docs/validation.md's table).

A regression guard: bags/results.json is what ``make bags`` wrote with this code, so it
detects a change, it proves nothing. The proof of the table's numbers is
test_readme_numbers.py (the bags' own truth and the paper's closed-form fixed point).
"""

from __future__ import annotations

import json

import pytest
from helpers import ROOT
from sensorless_speed.estimators import ESTIMATORS
from sensorless_speed_ros.bag import read_samples
from sensorless_speed_ros.cli.bag_validation import load_settings, validate

RESULTS = json.loads((ROOT / "bags" / "results.json").read_text())


@pytest.mark.parametrize("name", sorted(RESULTS))
def test_shipped_bag_reproduces_results_regression_guard(name):
    bag = ROOT / "bags" / name
    motor, params, changes = load_settings(ROOT / "config" / f"{name}.yaml")
    rows, *_ = validate(read_samples(bag), motor, params, list(ESTIMATORS), changes)
    expected = {r["method"]: r for r in RESULTS[name]}
    for row in rows:
        exp = expected[row["method"]]
        for key, value in exp.items():
            if isinstance(value, float):
                assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12), (name, key)
            else:
                assert row[key] == value, (name, key)


def test_the_docs_show_the_shipped_results():
    """docs/validation.md's block of ``make bags`` is what make_bags wrote (bags/results.md)."""
    from sensorless_speed.docblocks import blocks

    text = (ROOT / "docs" / "validation.md").read_text()
    (block,) = [b for b in blocks(text) if b.command == "make bags"]
    assert block.content == (ROOT / "bags" / "results.md").read_text().rstrip("\n")


def test_bags_fit_the_repository():
    size = sum(f.stat().st_size for f in (ROOT / "bags").rglob("*") if f.is_file())
    assert size < 20 * 2**20
