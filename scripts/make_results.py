#!/usr/bin/env python3
"""Regenerate the published results: results/*.csv|png|log and docs/results.md.

From a fresh state (an empty map cache, the previous result files removed) it runs

1. the completeness benchmark on the narrow 2R passage
   (``cspace-ompl bench completeness configs/problems/narrow_2r.yaml ...``), and
2. the MotionBenchMaker benchmark on ``table_pick_panda`` (first 20 problems)
   (``cspace-ompl bench mbm ../shared/mbm/panda/table_pick_panda ...``),

each as a subprocess exactly as a user would type it, then writes docs/results.md (tables, plots,
machine, library versions, the commands) and, when README.md has the markers
``<!-- results:start -->`` and ``<!-- results:end -->``, replaces the text between them (and only
that) with a short summary. Run from anywhere::

    python scripts/make_results.py                     # about 10 minutes on 2 cores
    python scripts/make_results.py --quick             # a smoke run (seconds), writes to /tmp
    python scripts/make_results.py --mbm-dir PATH --mbm-limit 20

The MotionBenchMaker data are not part of this repository; ``--mbm-dir`` points at them (default
``../shared/mbm/panda/table_pick_panda`` relative to the repository root).
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cspace_ompl import bench
from cspace_ompl.bench.tables import percent, to_float, truthy

ROOT = Path(__file__).resolve().parents[1]

START, END = "<!-- results:start -->", "<!-- results:end -->"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--problem", default="configs/problems/narrow_2r.yaml")
    p.add_argument("--resolutions", default="16,32,64,128,256,512,1024")
    p.add_argument("--bounds", default="link,joint,global")
    p.add_argument("--approx", default="inner,inner_walk,outer,exact")
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--time", type=float, default=1.0, help="completeness: time per run [s]")
    p.add_argument("--mbm-dir", default="../shared/mbm/panda/table_pick_panda",
                   help="MotionBenchMaker folder (relative to the repository root)")
    p.add_argument("--mbm-limit", type=int, default=20)
    p.add_argument("--mbm-time", type=float, default=5.0, help="MBM: time per run [s]")
    p.add_argument("--mbm-approx", default="inner,exact")
    p.add_argument("--skip-mbm", action="store_true")
    p.add_argument("--results", default="results", help="output folder (relative to the root)")
    p.add_argument("--docs", default="docs/results.md")
    p.add_argument("--readme", default="README.md")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 2 resolutions, 1 trial, 2 MBM problems, output in a temp dir, "
                        "README untouched")
    return p.parse_args(argv)


def run(cmd: list[str], shown: str) -> tuple[str, float]:
    """Run a command from the repository root, echo and capture its stdout; (stdout, seconds)."""
    print(f"$ {shown}", flush=True)
    t0 = time.perf_counter()
    env = dict(os.environ)
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    lines = []
    assert proc.stdout is not None
    for line in proc.stdout:
        print(line, end="", flush=True)
        lines.append(line)
    err = proc.stderr.read() if proc.stderr else ""
    code = proc.wait()
    if code != 0:
        sys.stderr.write(err)
        raise SystemExit(f"command failed with exit code {code}: {shown}")
    return "".join(lines), time.perf_counter() - t0


def cli(*words: str) -> tuple[list[str], str]:
    """(argv to run, the command as documented)."""
    return [sys.executable, "-m", "cspace_ompl.cli", *words], \
        "cspace-ompl " + " ".join(shlex.quote(w) for w in words)


# ------------------------------------------------------------------------------------ markdown
def completeness_section(csv_path: Path, csv_rel: str, png_rel: str, log_rel: str, command: str,
                         seconds: float) -> tuple[str, str]:
    """(section for docs/results.md, short summary for the README)."""
    meta, rows = bench.read_results_csv(csv_path)
    problem = rows[0]["problem"] if rows else "?"
    bounds = list(dict.fromkeys(r["bound"] for r in rows if r["bound"]))
    main_bound = "link" if "link" in bounds else (bounds[0] if bounds else "")
    main = [r for r in rows if r["bound"] in (main_bound, "")]
    n_star = to_float(meta.get("predicted_resolution"))

    def first(pred, approx, bound=main_bound):
        xs = [int(r["resolution"]) for r in rows
              if r["approx"] == approx and r["bound"] == bound and pred(r)]
        return min(xs) if xs else None

    full = lambda r: r["found"] == r["trials"]
    conn = lambda r: truthy(r["free_connected"])
    lines = [f"## Completeness against resolution: `{problem}`", ""]
    lines += [f"Command ({seconds:.0f} s):", "", "```bash", command, "```", ""]
    if not math_isnan(n_star):
        lines += [f"The problem states a C-space clearance of {meta.get('clearance')}, so grids "
                  f"whose cells are smaller than it are predicted complete: N > N* = "
                  f"{n_star:.1f} cells per joint (`bench.clearance_prediction`). That bound is "
                  "what a grid labelled by an oracle needs; certified labels need the cell's "
                  "margin test to pass too, which depends on the workspace clearance of the "
                  "path, so the certified inner approximation may need a finer grid.", ""]
    facts = []
    for approx, what in (("inner", "inner (FREE states, certified motions: a motion may cross cells "
                                   "that are not FREE when the segment check certifies it) succeeds "
                                   "in every trial"),
                         ("inner_walk", "The pure inner approximation (FREE states and motions) "
                                        "succeeds in every trial")):
        n = first(full, approx)
        if any(r["approx"] == approx for r in rows):
            facts.append(f"- {what} from N = {n}." if n else f"- {what}: at no N tried.")
    n = first(conn, "inner")
    facts.append(f"- FREE cells ({main_bound} bound) connect start and goal from N = {n}."
                 if n else f"- FREE cells ({main_bound} bound) connect start and goal at no N tried.")
    for b in bounds:
        if b != main_bound:
            nb = first(conn, "inner", b)
            facts.append(f"- with the {b} bound: from N = {nb}." if nb
                         else f"- with the {b} bound: at no N tried.")
    outer = sorted((r for r in main if r["approx"] == "outer"), key=lambda r: int(r["resolution"]))
    if outer:
        rates = ", ".join(f"{percent(r['invalid_rate'])} at {r['resolution']}" for r in outer)
        facts.append(f"- outer paths failing verification: {rates}. The outer approximation is "
                     "complete, not sound: its colliding configurations lie in UNKNOWN cells, "
                     "whose volume and depth shrink with h, but RRTConnect paths through a narrow "
                     "passage graze the obstacles, so the rate falls slowly.")
    bad_inner = sum(int(r["not_certified"]) for r in rows if r["approx"].startswith("inner"))
    facts.append(f"- inner paths failing verification, all resolutions and bounds: {bad_inner}.")
    lines += ["Measured:", ""] + facts + [""]
    lines += ["Planning runs stop at a wall-clock limit, so where a channel has only just opened "
              "the success count can differ by a trial or two between runs on a loaded machine; "
              "the map columns (FREE / UNKNOWN volume, connectivity, queries) are deterministic.",
              ""]
    lines += [f"![completeness]({png_rel})", ""]
    lines += [f"Per resolution ({main_bound} bound; {rows[0]['trials'] if rows else '?'} seeded "
              f"trials of {rows[0]['time_limit'] if rows else '?'} s each, seeds in the CSV):", ""]
    lines += [bench.markdown_table(bench.COMPLETENESS_TABLE_HEADER,
                                   bench.completeness_table_rows(main)), ""]
    if len(bounds) > 1:
        res = sorted({int(r["resolution"]) for r in rows if r["resolution"]})
        header = ["N"] + [f"FREE {b}" for b in bounds] + [f"inner found {b}" for b in bounds]
        body = []
        for n in res:
            line: list = [n]
            for b in bounds:
                r = next((x for x in rows if x["bound"] == b and x["resolution"] == str(n)), None)
                line.append(percent(r["free_fraction"]) if r else "-")
            for b in bounds:
                r = next((x for x in rows if x["bound"] == b and x["resolution"] == str(n)
                          and x["approx"] == "inner"), None)
                line.append(f"{r['found']}/{r['trials']}" if r else "-")
            body.append(line)
        lines += ["Certified FREE volume and inner success by displacement bound:", "",
                  bench.markdown_table(header, body), ""]
    lines += [f"Files: [{csv_path.name}]({csv_rel}) (one row per "
              "combination, columns in `cspace_ompl.bench.COMPLETENESS_DOC`), "
              f"[{Path(log_rel).name}]({log_rel}) (OMPL benchmark log).", ""]
    readme = [f"**Completeness on `{problem}`** (its clearance predicts N > {n_star:.1f}): "
              + " ".join(f.lstrip("- ") for f in facts[:3])]
    return "\n".join(lines), "\n".join(readme)


def baseline_check(robot_name: str) -> str:
    """What the MotionBenchMaker baseline's ``isValid`` computed, read off the code that ran it.

    ``cspace-ompl bench mbm`` has no ``--backend``: it plans the baseline with
    ``plan(approx="exact", motion=...)`` on the robot's default distance backend, whose exact-mode
    checker (``cspace_ompl.ompl.validity.ExactChecker``) calls ``ExactDistance.in_collision_batch``:
    the backend's collision-only ``collision_batch`` when it has one, else the signed distance.
    """
    from cspace_ompl.distance import default_backend_name, make_backend
    from cspace_ompl.robot import load_robot
    from cspace_ompl.scene import Scene

    robot = load_robot(robot_name)
    name = default_backend_name(robot)
    backend = make_backend(name, robot, Scene(()))
    from cspace_ompl.distance.base import DistanceBackend

    collide = type(backend).collision_batch
    head = f"The baseline's `isValid` is cspace_ompl's exact-mode check on the `{name}` backend"
    if collide is DistanceBackend.collision_batch:  # the default: the sign of the distance
        return f"{head}: the exact signed distance (valid when positive), not a collision-only check."
    how = (": Pinocchio's `computeCollisions`, stopping at the first colliding pair"
           if "computeCollisions" in (collide.__doc__ or "") else "")
    return (f"{head}: a collision-only check (`{type(backend).__name__}.collision_batch`{how}), "
            "the query an OMPL user's own checker makes (`scripts/bench_ompl.py` times one "
            "written directly against Pinocchio).")


def mbm_section(csv_path: Path, csv_rel: str, png_rel: str, log_rel: str, command: str,
                seconds: float) -> tuple[str, str]:
    meta, rows = bench.read_results_csv(csv_path)
    set_name = rows[0]["set"] if rows else "?"
    summary = bench.mbm_summary(rows)
    problems = sorted({r["request"] for r in rows})
    skipped = sorted({r["request"] for r in rows if truthy(r["skipped"])})
    notes = {r["request"]: r["note"] for r in rows if truthy(r["skipped"])}
    lines = [f"## MotionBenchMaker: `{set_name}` (first {len(problems)} problems)", ""]
    lines += [f"Command ({seconds:.0f} s):", "", "```bash", command, "```", ""]
    lines += [f"Robot `{meta.get('robot')}` (example-robot-data capsules, fingers at 0.04 m). "
              f"Modes: `inner` (certified map, certified motions), `exact` (exact states, "
              f"certified motions) and `baseline`, what an OMPL user writes without cspace_ompl: "
              f"{meta.get('planner')}, an exact `isValid` and OMPL's discrete motion check "
              f"({meta.get('baseline_motion')}). Every returned path was then verified by the "
              "certified segment check; \"collide\" means it found a configuration in "
              "collision, \"uncertified\" that it could neither certify nor find a collision. "
              "Times and queries are medians over the planned problems. "
              + baseline_check(str(meta.get("robot"))), ""]
    if skipped:
        lines += [f"{len(skipped)} of {len(problems)} problems have a start or goal that is invalid "
                  "for this robot model (exact check); they are counted, not planned:", ""]
        lines += [f"- `{k}`: {notes[k]}" for k in skipped] + [""]
    else:
        lines += [f"All {len(problems)} problems have a valid start and goal for this robot model "
                  "(exact check).", ""]
    lines += [bench.markdown_table(bench.MBM_TABLE_HEADER, summary), ""]
    lines += [f"![mbm]({png_rel})", ""]
    lines += [f"Files: [{csv_path.name}]({csv_rel}) (one row per problem "
              "and mode, columns in `cspace_ompl.bench.MBM_DOC`), "
              f"[{Path(log_rel).name}]({log_rel}) (OMPL benchmark log).", ""]
    by_mode = {r[0]: r for r in summary}
    parts = []
    for mode, r in by_mode.items():
        parts.append(f"{mode}: {r[3]}/{r[2]} found, {r[5]} collide, median {r[7]}")
    readme = (f"**MotionBenchMaker `{set_name}`** ({len(problems)} problems, {len(skipped)} with an "
              f"invalid start or goal): " + "; ".join(parts) + ".")
    return "\n".join(lines), readme


def math_isnan(x: float) -> bool:
    return x != x


def machine_section(versions: dict[str, str], make_command: str, total: float) -> str:
    mi = bench.machine_info()
    lines = ["## Machine and versions", "",
             f"- CPU: {mi['cpu']}, {mi['nproc']} cores (nproc), {mi['os']}",
             f"- Python {platform.python_version()}"]
    lines += [f"- {k} {v}" for k, v in versions.items() if k != "python"]
    lines += ["", f"Generated by `{make_command}` in {total / 60:.1f} min.", ""]
    return "\n".join(lines)


def update_readme(readme: Path, text: str) -> bool:
    """Replace what is between the markers (exclusive) with ``text``; False without markers."""
    if not readme.is_file():
        return False
    old = readme.read_text()
    i, j = old.find(START), old.find(END)
    if i < 0 or j < 0 or j < i:
        return False
    new = old[:i + len(START)] + "\n" + text.strip() + "\n" + old[j:]
    if new != old:
        from cspace_ompl.io_util import atomic_write_text

        atomic_write_text(readme, new)
    return True


# ------------------------------------------------------------------------------------ main
def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    t_start = time.perf_counter()
    make_command = "python scripts/make_results.py" + (
        " " + " ".join(shlex.quote(x) for x in (argv if argv is not None else sys.argv[1:]))
        if (argv if argv is not None else sys.argv[1:]) else "")
    if a.quick:
        a.resolutions, a.bounds, a.trials, a.time = "32,64", "link", 1, 0.3
        a.mbm_limit, a.mbm_time = 2, 2.0
        out_root = Path(tempfile.mkdtemp(prefix="cspace_results_"))
        results, docs, readme = out_root / "results", out_root / "results.md", None
    else:
        results, docs, readme = ROOT / a.results, ROOT / a.docs, ROOT / a.readme
    results.mkdir(parents=True, exist_ok=True)
    # Fresh state: no cached maps from earlier runs, no stale result files.
    os.environ["CSPACE_OMPL_CACHE"] = tempfile.mkdtemp(prefix="cspace_cache_")
    problem_name = Path(a.problem).stem
    c_csv = results / f"completeness_{problem_name}.csv"
    c_png, c_log = c_csv.with_suffix(".png"), c_csv.with_suffix(".log")
    mbm_dir = Path(a.mbm_dir)
    set_name = mbm_dir.name
    m_csv = results / f"mbm_{set_name}.csv"
    m_png, m_log = m_csv.with_suffix(".png"), m_csv.with_suffix(".log")
    for f in (c_csv, c_png, c_log, m_csv, m_png, m_log):
        f.unlink(missing_ok=True)

    def rel(p: Path) -> str:
        try:
            return str(p.relative_to(ROOT))
        except ValueError:
            return str(p)

    argv_c, shown_c = cli("bench", "completeness", a.problem, "--resolutions", a.resolutions,
                          "--bounds", a.bounds, "--approx", a.approx, "--trials", str(a.trials),
                          "--time", f"{a.time:g}", "--out", rel(c_csv), "--plot", rel(c_png),
                          "--ompl-log", rel(c_log))
    _, sec_c = run(argv_c, shown_c)
    doc_dir = docs.parent

    def from_docs(p: Path) -> str:
        return os.path.relpath(p, doc_dir)

    c_text, c_readme = completeness_section(c_csv, from_docs(c_csv), from_docs(c_png), from_docs(c_log),
                                            shown_c, sec_c)
    sections = [c_text]
    readme_parts = [c_readme]
    mbm_abs = (ROOT / mbm_dir) if not mbm_dir.is_absolute() else mbm_dir
    if a.skip_mbm:
        print("MotionBenchMaker benchmark skipped (--skip-mbm)")
    elif not mbm_abs.is_dir():
        print(f"note: {mbm_abs} not found: MotionBenchMaker benchmark skipped")
        sections.append(f"## MotionBenchMaker\n\nNot run: `{a.mbm_dir}` was not found.\n")
    else:
        argv_m, shown_m = cli("bench", "mbm", a.mbm_dir, "--approx", a.mbm_approx, "--limit",
                              str(a.mbm_limit), "--time", f"{a.mbm_time:g}", "--seed", "0",
                              "--out", rel(m_csv), "--plot", rel(m_png), "--ompl-log", rel(m_log))
        _, sec_m = run(argv_m, shown_m)
        m_text, m_readme = mbm_section(m_csv, from_docs(m_csv), from_docs(m_png), from_docs(m_log),
                                       shown_m, sec_m)
        sections.append(m_text)
        readme_parts.append(m_readme)
    total = time.perf_counter() - t_start
    meta, _ = bench.read_results_csv(c_csv)
    versions = {k.split(".", 1)[1]: v for k, v in meta.items() if k.startswith("version.")}
    header = ["# Results", "",
              "Generated by `scripts/make_results.py`; do not edit by hand (rerun the script). "
              "The OMPL benchmark logs load into Planner Arena's database with "
              "`ompl_benchmark_statistics results/<name>.log -d results/<name>.db`.", ""]
    text = "\n".join(header) + "\n" + "\n".join(sections) + "\n" + machine_section(
        versions, make_command, total)
    from cspace_ompl.io_util import atomic_write_text

    atomic_write_text(docs, text)
    print(f"\n{rel(docs)} written ({total / 60:.1f} min)")
    if readme is not None:
        summary = "\n\n".join(readme_parts + [f"Details, plots and the commands: "
                                              f"[{rel(docs)}]({rel(docs)})."])
        if update_readme(readme, summary):
            print(f"{rel(readme)}: results section updated (between {START} and {END})")
        else:
            print(f"note: {rel(readme)} has no {START} ... {END} markers; not edited. "
                  f"Summary for it:\n{summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
