"""Benchmarks: CSV columns, provenance, OMPL benchmark logs, the clearance prediction, MBM runs."""

from __future__ import annotations

import ast
import math
import shlex
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

from cspace_ompl.maps.connectivity import grid_connects

import numpy as np
import pytest

from cspace_ompl import bench, versions
from cspace_ompl.cli import build_parser, main
from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import ConfigError
from cspace_ompl.maps import io as map_io
from cspace_ompl.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "configs" / "problems"
MBM_CANDIDATES = (Path("/work/shared/mbm/panda/table_pick_panda"),
                  ROOT.parent / "shared" / "mbm" / "panda" / "table_pick_panda")
MBM_DIR = next((p for p in MBM_CANDIDATES if p.is_dir()), None)
needs_mbm = pytest.mark.skipif(MBM_DIR is None, reason="MotionBenchMaker data not available")


# ------------------------------------------------------------------------------- completeness
def _tiny_argv(d: Path) -> list[str]:
    return ["bench", "completeness", str(PROBLEMS / "seed_2r.yaml"), "--resolutions", "32",
            "--approx", "inner,outer,exact", "--trials", "1", "--time", "0.2",
            "--out", str(d / "c.csv"), "--plot", str(d / "c.png"), "--ompl-log", str(d / "c.log")]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One resolution, one trial, 0.2 s, through the CLI exactly as a user runs it."""
    d = tmp_path_factory.mktemp("bench")
    code = main(_tiny_argv(d))
    assert code == 0
    return d / "c.csv", d / "c.png", d / "c.log"


def test_completeness_csv_has_the_documented_columns(tiny):
    out, png, _ = tiny
    meta, rows = bench.read_results_csv(out)
    header = next(line for line in out.read_text().splitlines() if not line.startswith("#"))
    assert tuple(header.split(",")) == bench.COMPLETENESS_COLUMNS
    assert set(bench.COMPLETENESS_DOC) == set(bench.COMPLETENESS_COLUMNS)
    assert [r["approx"] for r in rows] == ["inner", "outer", "exact"]
    for r in rows:
        assert r["trials"] == "1" and r["seeds"] == "0"
        assert 0 <= int(r["found"]) <= 1
        assert int(r["not_certified"]) <= int(r["found"])
        assert r["time_limit"] == "0.2"
    inner, outer, exact = rows
    assert inner["resolution"] == "32" and inner["bound"] == "link"
    assert math.isclose(float(inner["free_fraction"]) + float(inner["occupied_fraction"])
                        + float(inner["unknown_fraction"]), 1.0, abs_tol=1e-5)
    assert int(inner["map_queries"]) == 32 * 32
    assert int(inner["total_queries"]) == int(inner["map_queries"]) + int(inner["plan_queries_total"])
    assert exact["resolution"] == "" and exact["map_queries"] == "0"
    for key in ("command", "date", "nproc", "cpu", "version.ompl", "version.cspace_ompl",
                "problem_hash"):
        assert meta.get(key), key
    assert "bench completeness" in meta["command"]
    assert png.stat().st_size > 1000


def test_completeness_prints_the_table(tmp_path, capsys):
    options = bench.CompletenessOptions(resolutions=(16,), bounds=("link",), approxes=("outer",),
                                        planners=("RRTConnect",), trials=1, time=0.2)
    rows = bench.run_completeness(PROBLEMS / "seed_2r.yaml", bench.Outputs(tmp_path / "r.csv"),
                                  options)
    text = capsys.readouterr().out
    assert len(rows) == 1 and "not certified" in text and "results ->" in text


def test_the_recorded_command_parses_to_the_same_arguments(tiny):
    out, _, _ = tiny
    meta, _ = bench.read_results_csv(out)
    words = shlex.split(meta["command"])
    assert words[0] == "cspace-ompl"
    parser = build_parser()
    assert parser.parse_args(words[1:]) == parser.parse_args(_tiny_argv(out.parent))


def test_the_recorded_completeness_command_keeps_the_seed():
    options = bench.CompletenessOptions(resolutions=(8,), seed=5)
    assert "--seed 5" in bench.completeness_command("p.yaml", options, bench.Outputs("r.csv"))


def test_the_recorded_mbm_command_keeps_planner_and_baseline():
    options = bench.MbmOptions(planner="RRT", baseline=0.01)
    cmd = bench.mbm_command("dir", options, bench.Outputs("r.csv"))
    assert "--planner RRT" in cmd and "--baseline 0.01" in cmd


def test_options_take_sequences_or_command_line_text():
    text = bench.CompletenessOptions(resolutions="8, 16", bounds="link,joint", approxes="inner",
                                     planners="RRTConnect", trials=3, time=1)
    seqs = bench.CompletenessOptions(resolutions=[8, 16], bounds=("link", "joint"),
                                     approxes=["inner"], planners=("RRTConnect",), trials=3,
                                     time=1.0)
    assert text == seqs and text.resolutions == (8, 16) and isinstance(text.time, float)
    for bad in ({"resolutions": "0"}, {"resolutions": "8,x"}, {"bounds": "sideways"},
                {"approxes": " , "}, {"planners": "Dijkstra"}):
        with pytest.raises(ConfigError):
            bench.CompletenessOptions(**bad)
    assert bench.MbmOptions(approxes="inner,outer").approxes == ("inner", "outer")
    assert bench.MbmOptions(baseline="0.01").baseline == 0.01
    assert bench.MbmOptions(baseline=None).baseline == bench.BASELINE_MOTION
    for bad in ({"baseline": "fine"}, {"approxes": "inner,sideways"}):
        with pytest.raises(ConfigError):
            bench.MbmOptions(**bad)


def test_ompl_log_parses_with_ompls_own_reader(tiny, tmp_path):
    """The log goes through ompl.tools.readBenchmarkLog (what ompl_benchmark_statistics.py runs)."""
    out, _, log = tiny
    _, rows = bench.read_results_csv(out)
    db = tmp_path / "bench.db"
    bench.ompl_log_to_database(log, db)
    con = sqlite3.connect(db)
    (name, timelimit, version), = con.execute(
        "SELECT name, timelimit, version FROM experiments").fetchall()
    assert name == "completeness_seed_2r" and timelimit == pytest.approx(0.2)
    assert version.startswith("OMPL ")
    planners = [n for (n,) in con.execute("SELECT name FROM plannerConfigs ORDER BY id")]
    assert planners == ["RRTConnect_inner_link_N=32", "RRTConnect_outer_link_N=32",
                        "RRTConnect_exact"]
    cols = {c[1] for c in con.execute("PRAGMA table_info(runs)")}
    assert {"time", "solved", "status", "certified", "distance_queries", "seed"} <= cols
    solved = [s for (s,) in con.execute("SELECT solved FROM runs ORDER BY id")]
    assert solved == [int(r["found"]) for r in rows]
    views = {n for (n,) in con.execute("SELECT name FROM sqlite_master WHERE type='view'")}
    assert "bestPlannerConfigs" in views


def test_ompl_benchmark_statistics_script_reads_the_log(tiny, tmp_path):
    try:
        import ompl.ompl_benchmark_statistics  # noqa: F401
    except ImportError:
        pytest.skip("ompl_benchmark_statistics.py is not shipped with this OMPL")
    _, _, log = tiny
    db = tmp_path / "script.db"
    subprocess.run([sys.executable, "-m", "ompl.ompl_benchmark_statistics", str(log), "-d",
                    str(db)], check=True, capture_output=True, timeout=60)
    con = sqlite3.connect(db)
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 3


def test_ompl_log_text_round_trips_missing_values(tmp_path):
    runs = ((0, 1, 0.5, True, bench.STATUS_EXACT, True, False, 1.25, 3, 10, 9, 100, 20),
            (0, 2, 1.0, False, bench.STATUS_TIMEOUT, None, None, math.nan, None, 50, 40, 300, 0))
    planner = bench.LogPlanner("my planner; v2", (("note", "a;b"),), bench.RUN_PROPERTIES, runs)
    text = bench.ompl_log_text("exp", [planner], time_limit=1.0, total_time=2.0, seed=3,
                               setup="line 1\nline 2", properties={"count": 2, "x": 0.5})
    assert text.splitlines()[0].startswith("OMPL version ")
    log = tmp_path / "x.log"
    log.write_text(text)
    db = tmp_path / "x.db"
    bench.ompl_log_to_database(log, db)
    con = sqlite3.connect(db)
    got = con.execute("SELECT seed, solved, certified, solution_length FROM runs ORDER BY id").fetchall()
    assert got == [(1, 1, 1, 1.25), (2, 0, None, None)]
    assert con.execute("SELECT count, x FROM experiments").fetchone() == (2, 0.5)


def test_ompl_log_rejects_a_short_run():
    planner = bench.LogPlanner("p", (), bench.RUN_PROPERTIES, ((1, 2),))
    with pytest.raises(ValueError):
        bench.ompl_log_text("exp", [planner], time_limit=1.0, total_time=1.0)


# ------------------------------------------------------------------------------- prediction
def test_clearance_prediction_of_the_narrow_passage():
    problem = load_problem(PROBLEMS / "narrow_2r.yaml")
    pred = bench.clearance_prediction(problem)
    assert pred.norm == "max" and pred.step == pytest.approx(problem.clearance)
    assert pred.resolution == pytest.approx(2 * math.pi / problem.clearance)
    assert not pred.predicts(int(pred.resolution)) and pred.predicts(int(pred.resolution) + 1)
    assert bench.clearance_prediction(load_problem(PROBLEMS / "seed_2r.yaml")) is None


def test_clearance_prediction_scales_with_the_norm():
    robot = SimpleNamespace(n=4, lower=np.zeros(4), upper=np.array([1.0, 2.0, 1.0, 1.0]))
    for norm, factor in (("max", 1.0), ("l2", 2.0), ("l1", 4.0)):
        pred = bench.clearance_prediction(SimpleNamespace(clearance=0.1, clearance_norm=norm,
                                                          robot=robot, source="p.yaml"))
        assert pred.step == pytest.approx(0.1 / factor)
        assert pred.resolution == pytest.approx(2.0 * factor / 0.1)
    with pytest.raises(ConfigError):
        bench.clearance_prediction(SimpleNamespace(clearance=0.1, clearance_norm="l7",
                                                   robot=robot, source="p.yaml"))


# ------------------------------------------------------------------------------- connectivity
def _grid(labels: np.ndarray, wraps: bool, tmp_path):
    """A uniform grid of the given labels over a 2-joint planar arm on [-pi, pi]^2 (continuous
    joints, or revolute ones with those limits)."""
    from cspace_ompl.maps.grid import UniformGrid
    from cspace_ompl.robot import load_robot

    spec = tmp_path / f"arm_{wraps}.yaml"
    spec.write_text("type: planar_arm\nlinks: [1.0, 0.7]\nradius: 0.0\n"
                    + ("continuous: true\n" if wraps else
                       "continuous: false\nlimits: [[-3.141592653589793, 3.141592653589793], "
                       "[-3.141592653589793, 3.141592653589793]]\n"))
    robot = load_robot(str(spec))
    res = np.array(labels.shape, dtype=np.int64)
    return UniformGrid(None, robot, res, robot.lower, robot.upper, "link",
                       labels.ravel().astype(np.uint8), np.zeros(labels.size), labels.size)


def _cell_centre(grid, k) -> np.ndarray:
    return grid.lower + (np.asarray(k) + 0.5) * grid.h


def test_grid_connects_through_the_seam_of_continuous_joints(tmp_path):
    L = np.zeros((4, 4), dtype=np.uint8)
    L[1, 0] = L[1, 3] = 1  # FREE only at both ends of row 1: adjacent across theta2 = +-pi
    for wraps, expect in ((True, True), (False, False)):
        g = _grid(L, wraps, tmp_path)
        assert grid_connects(g, _cell_centre(g, (1, 0)), _cell_centre(g, (1, 3)), "inner") is expect


def test_outer_connectivity_counts_corners_inner_does_not(tmp_path):
    L = np.full((4, 4), 2, dtype=np.uint8)
    L[0, 0] = L[1, 1] = 1  # two FREE cells sharing only a corner
    g = _grid(L, False, tmp_path)
    start, goal = _cell_centre(g, (0, 0)), _cell_centre(g, (1, 1))
    assert grid_connects(g, start, goal, "outer")
    assert not grid_connects(g, start, goal, "inner")
    L = np.full((4, 4), 2, dtype=np.uint8)
    L[0, 0] = L[3, 3] = 0  # corner to corner across both seams
    for wraps, expect in ((True, True), (False, False)):
        g = _grid(L, wraps, tmp_path)
        assert grid_connects(g, _cell_centre(g, (0, 0)), _cell_centre(g, (3, 3)), "outer") is expect


# ------------------------------------------------------------------------------- helpers
def test_parse_list():
    assert bench.parse_list("8, 16,32", int) == [8, 16, 32]
    assert bench.parse_list(["inner"], str, valid=bench.APPROXES) == ["inner"]
    with pytest.raises(ConfigError):
        bench.parse_list("8,x", int, what="resolutions")
    with pytest.raises(ConfigError):
        bench.parse_list("inner,sideways", str, what="approx", valid=bench.APPROXES)
    with pytest.raises(ConfigError):
        bench.parse_list(" , ", str)


def test_tables_render_every_row():
    rows = [{"mode": "inner", "skipped": 0, "found": 1, "certified": 1, "colliding": 0,
             "time": 0.1, "distance_queries": 10},
            {"mode": "baseline", "skipped": 0, "found": 1, "certified": 0, "colliding": 1,
             "time": 0.05, "distance_queries": 5},
            {"mode": "baseline", "skipped": 1, "found": 0}]
    body = bench.mbm_summary(rows)
    assert body[0][:7] == ["inner", 1, 1, 1, 1, 0, 0]
    assert body[1][:7] == ["baseline", 2, 1, 1, 0, 1, 0]
    text = bench.text_table(bench.MBM_TABLE_HEADER, body)
    md = bench.markdown_table(bench.MBM_TABLE_HEADER, body)
    assert len(text.splitlines()) == 4 and len(md.splitlines()) == 4


# ------------------------------------------------------------------------------- MotionBenchMaker
@needs_mbm
def test_mbm_csv_has_the_documented_columns(tmp_path, capsys):
    out, log = tmp_path / "m.csv", tmp_path / "m.log"
    code = main(["bench", "mbm", str(MBM_DIR), "--limit", "2", "--time", "2", "--out", str(out),
                 "--ompl-log", str(log)])
    assert code == 0
    header = next(line for line in out.read_text().splitlines() if not line.startswith("#"))
    assert tuple(header.split(",")) == bench.MBM_COLUMNS
    assert set(bench.MBM_DOC) == set(bench.MBM_COLUMNS)
    meta, rows = bench.read_results_csv(out)
    assert meta["robot"] == "panda_collision" and "baseline_motion" in meta
    assert [(r["request"], r["mode"]) for r in rows] == [
        (f"request000{k}.yaml", m) for k in (1, 2) for m in ("inner", "exact", "baseline")]
    for r in rows:
        if r["found"] == "1":
            assert r["certified"] in ("0", "1") and r["verify_reason"]
            if r["mode"] != "baseline":
                assert r["certified"] == "1"  # certified motions: always verified
    assert "baseline" in capsys.readouterr().out
    db = tmp_path / "m.db"
    bench.ompl_log_to_database(log, db)
    con = sqlite3.connect(db)
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 6


@needs_mbm
def test_mbm_counts_invalid_endpoints_instead_of_dropping_them(tmp_path):
    """Request 0006 of table_pick has its goal in self-collision for panda_collision."""
    for kind in ("request", "scene"):
        shutil.copy(MBM_DIR / f"{kind}0006.yaml", tmp_path / f"{kind}0006.yaml")
    runs: list = []
    rows = bench.mbm_sweep(tmp_path, approxes=("inner",), time=0.5, runs=runs)
    assert [r["mode"] for r in rows] == ["inner", "baseline"]
    for r in rows:
        assert r["skipped"] and r["start_valid"] and not r["goal_valid"]
        assert "goal in collision" in r["note"]
    assert [r.status for r in runs] == [bench.STATUS_INVALID_GOAL] * 2
    assert bench.mbm_summary(rows)[0][:3] == ["inner", 1, 0]


# ------------------------------------------------------------------------------- provenance
def test_one_library_versions_for_map_files_and_benchmarks():
    import scipy

    assert map_io.library_versions is versions.library_versions is bench.library_versions
    v = versions.library_versions()
    assert {"cspace_ompl", "numpy", "scipy", "pinocchio", "coal", "fcl", "ompl",
            "example-robot-data"} <= set(v)
    assert v["numpy"] == np.__version__ and v["scipy"] == scipy.__version__
    meta = bench.provenance("cmd")
    assert {f"version.{k}" for k in v} <= set(meta)
    assert meta["version.fcl"] == (v["fcl"] or "unknown")


# ------------------------------------------------------------------------------- samplers
def test_random_free_segments_have_free_ends_within_reach():
    problem = load_problem(PROBLEMS / "seed_2r.yaml")
    robot = problem.robot
    segs = bench.random_free_segments(ExactDistance(robot, problem.scene, "planar"), 20, seed=3,
                                      reach=0.5)
    oracle = ExactDistance(robot, problem.scene, "coal")  # another backend checks the ends
    assert len(segs) == 20
    for qa, qb in segs:
        assert oracle.distance(qa) > 0 and oracle.distance(qb) > 0
        assert np.all(np.abs(qb - qa) <= 0.5 + 1e-12)
        assert np.all(qb >= robot.lower) and np.all(qb <= robot.upper)
    again = bench.random_free_segments(ExactDistance(robot, problem.scene, "planar"), 20, seed=3,
                                       reach=0.5)
    assert all(np.array_equal(a, c) and np.array_equal(b, d) for (a, b), (c, d) in zip(segs, again))


# ------------------------------------------------------------------------------- layers
PACKAGE = ROOT / "cspace_ompl"


def _imported_modules(path: Path) -> set[str]:
    """Absolute names of what a source file imports (relative imports resolved), anywhere in it."""
    package = list(path.relative_to(ROOT).parts[:-1])
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            out.add(module)
            out.update(f"{module}.{a.name}" for a in node.names)
    return out


def _imports_bench(path: Path) -> bool:
    return any(m == "cspace_ompl.bench" or m.startswith("cspace_ompl.bench.")
               for m in _imported_modules(path))


def test_only_the_cli_and_the_bench_package_import_the_bench_package():
    """Benchmarks are the top layer: nothing below them reaches up."""
    cli = (PACKAGE / "cli.py", PACKAGE / "cli_commands.py")
    assert _imports_bench(cli[1])  # the scan sees the CLI's function-level import
    assert "cspace_ompl.versions.library_versions" in _imported_modules(PACKAGE / "maps" / "io.py")
    offenders = [str(p.relative_to(ROOT)) for p in sorted(PACKAGE.rglob("*.py"))
                 if PACKAGE / "bench" not in p.parents and p not in cli and _imports_bench(p)]
    assert offenders == []


def test_scripts_import_the_installed_package_not_each_other():
    scripts = sorted((ROOT / "scripts").glob("*.py"))
    names = {p.stem for p in scripts}
    assert {"bench_ompl", "bench_local_bounds", "make_results"} <= names
    for p in scripts:
        assert "sys.path" not in p.read_text(encoding="utf-8"), p.name
        assert not {m.split(".")[0] for m in _imported_modules(p)} & names, p.name


# ------------------------------------------------------------------------------- make_results
def _make_results_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_results", ROOT / "scripts" / "make_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_update_touches_only_the_marked_section(tmp_path):
    mr = _make_results_module()
    readme = tmp_path / "README.md"
    readme.write_text(f"# Title\n\nbefore\n{mr.START}\nold results\n{mr.END}\nafter\n")
    assert mr.update_readme(readme, "new table")
    assert readme.read_text() == f"# Title\n\nbefore\n{mr.START}\nnew table\n{mr.END}\nafter\n"
    plain = tmp_path / "PLAIN.md"
    plain.write_text("no markers here\n")
    assert not mr.update_readme(plain, "new table")
    assert plain.read_text() == "no markers here\n"


def test_results_describe_the_baseline_check_the_code_runs():
    mr = _make_results_module()
    coal = mr.baseline_check("panda_collision")
    assert "`coal` backend: a collision-only check" in coal and "computeCollisions" in coal
    planar = mr.baseline_check(str(ROOT / "configs" / "robots" / "planar_2r.yaml"))
    assert "`planar` backend: the exact signed distance" in planar
