"""Run every benchmark under test/bench and print their Markdown reports.

make bench          (writes test/bench/results.md too)
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

MODULES = [
    "bench_core",
    "bench_foc",
    "bench_validate",
    "bench_stream",
    "bench_ros",
    "bench_recorder",
    "bench_identify",
    "bench_drift",
    "bench_fleet",
    "bench_held_out",
    "bench_guard",
]


def main() -> int:
    out = []
    for name in MODULES:
        print(f"== {name}", file=sys.stderr, flush=True)
        out += importlib.import_module(name).main() + [""]
    text = "\n".join(out)
    print(text)
    (HERE / "results.md").write_text(text)
    from sensorless_speed.docblocks import write_block

    if write_block(HERE.parents[1] / "docs" / "design-notes.md", "make bench", text):
        print("docs/design-notes.md updated", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
