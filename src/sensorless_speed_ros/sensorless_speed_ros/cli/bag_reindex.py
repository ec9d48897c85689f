"""bag_reindex: repair a bag whose recorder never closed it (a crash) or that was cut.

    bag_reindex BAG [--output NEW_BAG] [--storage {mcap,sqlite3}] [--no-backup]

Reads every complete message of BAG's storage file (see
``sensorless_speed_ros.recovery``) and writes them into a finalised, indexed
bag: an mcap file with its summary and index, or an sqlite3 file with its
end-of-recording metadata, plus metadata.yaml. As ``ros2 bag reindex`` does,
BAG is repaired where it is; its original storage file is kept beside the new
one as ``<name>.orig`` (``--no-backup`` deletes it once the repaired bag is on
disk). ``--output`` writes the repaired bag elsewhere and leaves BAG as it
is. Prints what was recovered; exit code 2 with one line when nothing can be.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import bag as bg
from .. import recovery as rc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bag_reindex", description=__doc__.split("\n")[0])
    ap.add_argument("bag", type=Path, help="bag directory (or a lone .mcap/.db3 file)")
    ap.add_argument("-o", "--output", type=Path, help="write the repaired bag here instead")
    ap.add_argument(
        "-s", "--storage", choices=("mcap", "sqlite3"), help="storage of the repaired bag"
    )
    ap.add_argument(
        "--no-backup", action="store_true", help="delete the original storage file (in place)"
    )
    args = ap.parse_args(argv)
    if not args.bag.exists():
        print(f"bag_reindex: {args.bag}: no such file or directory", file=sys.stderr)
        return 2
    try:
        out, rec = rc.reindex(args.bag, args.output, args.storage, backup=not args.no_backup)
    except (rc.RecoveryError, bg.BagError) as exc:
        print(f"bag_reindex: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"bag_reindex: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    state = "finalised" if rec.finalised else "not finalised"
    print(
        f"{args.bag}: {rec.storage} file {rec.file.name} ({state}): "
        f"{len(rec.messages)} complete messages on {len(rec.topics)} topics, "
        f"{rec.bytes_ignored} of {rec.bytes_total} bytes ignored"
    )
    for note in rec.notes:
        print(f"note: {note}")
    if rec.orphans:
        print(f"note: {rec.orphans} messages of topics the file no longer describes were dropped")
    for t in rec.topics:
        print(f"  {t.topic} ({t.msgtype}): {t.msgcount}")
    kept = "" if args.output or args.no_backup else f"; original kept as {rec.file.name}.orig"
    print(f"wrote {out}{kept}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
