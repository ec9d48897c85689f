"""The README and docs: generated blocks well formed and, where cheap, equal to what their
command gives now; the README a user's guide of at most 300 lines whose links resolve;
the method registry the one source of every list of methods."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from helpers import ROOT
from sensorless_speed.docblocks import blocks, replace_block
from sensorless_speed.methods import METHODS, markdown_table, names

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: the commands that write blocks (each writes with docblocks.write_block)
COMMANDS = {
    "make compare",
    "make reproduce",
    "make bags",
    "python -m sensorless_speed.methods",
    "python test/bench/bench_fleet.py",
    "python -m sensorless_speed.tracking",
    "python test/bench/bench_identify.py",
    "python test/bench/bench_drift.py",
    "make bench",
    "python test/bench/bench_guard.py",
}


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_block_is_closed_dated_and_of_a_known_command(page):
    text = page.read_text()
    found = blocks(text)
    assert text.count("<!-- generated:") == len(found) == text.count("<!-- end generated -->")
    for b in found:
        assert b.command in COMMANDS, b.command
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", b.date or ""), (page.name, b.command)
        assert b.content.strip(), (page.name, b.command)


def test_the_methods_table_is_what_its_command_prints():
    (block,) = [b for b in blocks((ROOT / "README.md").read_text()) if "methods" in b.command]
    assert block.content == markdown_table()
    out = subprocess.run(
        [sys.executable, "-m", "sensorless_speed.methods"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.strip() == markdown_table()
    # one row a declared method, in the table's order
    rows = [line.split("|")[1].strip(" `") for line in block.content.splitlines()[2:]]
    assert rows == list(METHODS)


def test_the_constants_table_is_what_its_command_prints():
    from sensorless_speed.tracking import constants

    text = (ROOT / "docs" / "tracking.md").read_text()
    (block,) = [b for b in blocks(text) if b.command == "python -m sensorless_speed.tracking"]
    assert block.content == constants.markdown_table()
    # every constant of the declaration is the module's value the laws (and numba) use
    from dataclasses import fields

    for f in fields(constants.TrackingConstants):
        assert getattr(constants, f.name.upper()) == getattr(constants.TRACKING, f.name)


def test_replace_block_rewrites_only_its_block():
    text = (
        "a\n<!-- generated: x (2020-01-01) -->\nold\n<!-- end generated -->\nb\n"
        "<!-- generated: y (2020-01-01) -->\nkeep\n<!-- end generated -->\n"
    )
    new = replace_block(text, "x", "new\nlines", date="2026-12-22")
    assert new == text.replace("(2020-01-01) -->\nold", "(2026-12-22) -->\nnew\nlines", 1)
    assert [b.content for b in blocks(new)] == ["new\nlines", "keep"]
    with pytest.raises(KeyError):
        replace_block(text, "z", "")
    with pytest.raises(ValueError, match="has no"):
        blocks("<!-- generated: x (2020-01-01) -->\nopen\n")


def test_the_readme_is_a_users_guide_whose_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    for section in ("Install", "Quick start", "Nodes", "Connecting a real drive", "Testing"):
        assert f"\n## {section}" in text
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        assert (ROOT / target).exists(), target


def test_every_list_of_methods_derives_from_the_registry():
    from sensorless_speed.estimators import ESTIMATORS, needs_voltage
    from sensorless_speed.params import EstimatorParams, ParameterError

    from sensorless_speed import kernels

    assert list(ESTIMATORS) == list(METHODS) == list(kernels.METHOD_CODES)
    for name, m in METHODS.items():
        assert ESTIMATORS[name].method == name
        assert needs_voltage(name) == m.needs_voltage
        assert EstimatorParams(method=name).law_gain() == (20.0 if m.law == "gradient" else 0.0)
        step, rls = kernels.METHOD_CODES[name]
        assert step == kernels.KERNEL_STEPS[m.kernel_step] and rls == float(m.rls)
    assert set(names(law="tracking")) == {"frequency", "frequency_rls", "flux_pll", "hybrid"}
    with pytest.raises(ParameterError, match="one of paper, frequency"):
        EstimatorParams(method="nope")
    from sensorless_speed_ros.cli import speed_validate

    help_text = subprocess.run(
        [sys.executable, "-m", "sensorless_speed_ros.cli.speed_validate", "--help"],
        capture_output=True,
        text=True,
    ).stdout
    assert ", ".join(METHODS) in " ".join(help_text.split())
    assert speed_validate.resolve_methods(["all"], EstimatorParams()) == list(METHODS)
