"""Certified planning against the plain OMPL baseline on MotionBenchMaker problems (issue 9).

The experiment is :mod:`cspace_ompl.bench.speed` (its docstring says what is timed and how);
this script picks the problem sets, prints the table and writes every run as JSON.

    python scripts/bench_mbm_speed.py --mbm-root ../shared/mbm/panda --limit 20 --seeds 2
    python scripts/bench_mbm_speed.py --robot ur5_limited --limit 10   # random ends, MBM scenes
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import asdict
from pathlib import Path

from cspace_ompl.bench import markdown_table, provenance
from cspace_ompl.bench.speed import (
    MODES,
    mbm_problems,
    random_end_problems,
    speed_sweep,
    speed_table,
    warm_up,
)
from cspace_ompl.robot import load_robot

DEFAULT_MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--mbm-root", default=str(DEFAULT_MBM), help="folder of MotionBenchMaker sets")
    ap.add_argument("--sets", default="", help="comma-separated set names (default: all)")
    ap.add_argument("--robot", default="panda_collision",
                    help="panda_collision plans the sets' own requests; any other robot gets "
                         "random collision-free ends in the sets' scenes")
    ap.add_argument("--limit", type=int, default=20, help="problems with valid ends per set")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--time", type=float, default=10.0, help="planning time limit [s]")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--planner", default="RRTConnect",
                    help="OMPL planner of every mode (e.g. PRM, RRT, LazyPRM)")
    ap.add_argument("--json", metavar="OUT", help="write every run as JSON")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    robot = load_robot(args.robot)
    folders = sorted(d for d in Path(args.mbm_root).iterdir() if d.is_dir())
    if args.sets:
        folders = [d for d in folders if d.name in args.sets.split(",")]
    if args.robot == "panda_collision":
        sets = [(d.name, mbm_problems(d, robot, args.limit)) for d in folders]
    else:
        sets = [(d.name, random_end_problems(d, robot, args.limit)) for d in folders]
    modes = args.modes.split(",")
    first = next((ps[0] for _, ps in sets if ps), None)
    if first is not None:
        warm = warm_up(first, modes, args.planner)
        print("warm-up (first call of each mode in this process, untimed): "
              + ", ".join(f"{m} {s:.2f} s" for m, s in warm.items()), file=sys.stderr)
    rows = speed_sweep(sets, modes=modes, seeds=args.seeds, time_limit=args.time, log=sys.stderr,
                       planner=args.planner)
    head, body = speed_table(rows, modes)
    print(f"## {args.robot}, {args.planner}: certified plan() against the plain OMPL baseline "
          f"({args.seeds} seeds, {args.time:g} s limit)\n")
    print(markdown_table(head, body))
    cert = [r for r in rows if r.mode == "certified" and r.found]
    print(f"\ncertified paths: {len(cert)}, certified by verify: "
          f"{sum(bool(r.certified) for r in cert)}, dirty: {sum(r.dirty for r in cert)}, "
          f"repairs: {sum(r.repairs for r in cert)}")
    if args.json:
        Path(args.json).write_text(json.dumps({"provenance": provenance(" ".join(sys.argv)),
                                               "runs": [asdict(r) for r in rows]}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
