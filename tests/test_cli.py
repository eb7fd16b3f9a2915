"""The command line: the README's check command, JSON/npz outputs, help, and every bad input.

Bad input must give exactly one line ``error: ...`` on stderr naming the file and field, exit code 2,
and no traceback.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SEED = str(ROOT / "configs/problems/seed_2r.yaml")


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_check_reports_collision_with_the_first_seed_box(capsys):
    """In collision: exit code 1, and the closest pair names the box."""
    code, out, _ = run(["check", SEED, "--q", "1.5707963", "0", "--json"], capsys)
    assert code == 1
    r = json.loads(out)
    assert r["exit_code"] == 1 and r["in_collision"] is True and r["min_distance"] < 0
    (row,) = r["configurations"]
    from cspace_ompl.problem import load_problem

    first_box = load_problem(SEED).scene.obstacles[0].name
    assert row["closest"]["other"] == first_box and row["closest"]["link"] == "link1"
    assert row["in_collision"] is True and row["distance"] < 0
    code, out, _ = run(["check", SEED, "--q", "1.5707963", "0"], capsys)
    assert code == 1 and "COLLISION" in out and first_box in out


def test_check_start_and_goal_by_default(capsys):
    """Free: exit code 0."""
    code, out, _ = run(["check", SEED], capsys)
    assert code == 0 and "start" in out and "goal" in out and "COLLISION" not in out


def test_check_q_file_writes_named_arrays(tmp_path, capsys):
    Q = np.array([[1.5707963, 0.0], [0.0, 0.0], [-1.0, 0.5]])
    np.save(tmp_path / "Q.npy", Q)
    code, _, _ = run(["check", SEED, "--q-file", tmp_path / "Q.npy", "--out", tmp_path / "R.npz"],
                     capsys)
    assert code == 1  # the first row is in collision
    np.save(tmp_path / "free.npy", np.array([[2.4, 0.3], [-0.7, -0.5]]))  # start and goal
    assert run(["check", SEED, "--q-file", tmp_path / "free.npy"], capsys)[0] == 0
    with np.load(tmp_path / "R.npz", allow_pickle=False) as z:
        assert z["distance"].shape == (3,) and z["in_collision"].shape == (3,)
        assert bool(z["in_collision"][0]) and z["distance"][0] < 0


COMMANDS = [[], ["check"], ["build"], ["cells"], ["show"], ["plan"], ["verify"], ["problems"],
            ["bench"], ["bench", "completeness"], ["bench", "mbm"]]


@pytest.mark.parametrize("cmd", COMMANDS)
def test_help_explains_itself(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main(cmd + ["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "usage:" in out and len(out.splitlines()) > 3


def _subparsers(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                yield name, sp
                for sub_name, sub in _subparsers(sp):
                    yield f"{name} {sub_name}", sub


def test_help_shows_every_default():
    """Every option with a default value shows it; an option without one (None) or a flag says
    in its help what happens without it, or is a flag whose help reads as an action."""
    import argparse

    from cspace_ompl.cli import build_parser

    parser = build_parser()
    checked = 0
    for name, sp in [("", parser), *_subparsers(parser)]:
        text = " ".join(sp.format_help().split())
        for a in sp._actions:
            if not a.option_strings or a.help == argparse.SUPPRESS or a.required or isinstance(
                    a, (argparse._HelpAction, argparse._VersionAction)):
                continue
            assert a.help, (name, a.option_strings)
            if a.default is None:
                assert "default" in a.help, (name, a.option_strings)
            elif a.default is not False and a.default is not argparse.SUPPRESS:
                default = ",".join(map(str, a.default)) if isinstance(a.default, tuple) \
                    else str(a.default)
                assert f"(default: {a.default})" in text or f"(default: {default})" in text, \
                    (name, a.option_strings, a.default)
            checked += 1
    assert checked > 60


def test_version_and_python_dash_m():
    r = subprocess.run([sys.executable, "-m", "cspace_ompl", "--version"], capture_output=True,
                       text=True, timeout=120)
    from cspace_ompl import __version__

    assert r.returncode == 0 and r.stdout.startswith(f"cspace-ompl {__version__} (ompl ")


def test_problems_lists_the_bundled_ones(capsys):
    from cspace_ompl.examples import problem_names

    code, out, _ = run(["problems"], capsys)
    assert code == 0
    names = problem_names()
    assert {"seed_2r", "narrow_2r", "three_link", "panda_table_shelf"} <= set(names)
    assert all(any(line.startswith(n + " ") for line in out.splitlines()) for n in names)


@pytest.mark.parametrize("argv", [["-q", "check", "seed_2r"], ["check", "seed_2r", "-q"],
                                  ["-v", "check", "-q"], ["check", "-v", "seed_2r"],
                                  ["-vv", "problems"]])
def test_global_flags_before_or_after_the_command(argv, capsys):
    code, out, err = run(argv, capsys)
    assert code == 0 and "error" not in err
    from cspace_ompl.cli import build_parser

    args = build_parser().parse_args(argv)
    assert args.quiet == ("-q" in argv) and args.verbose == sum(a.count("v") for a in argv
                                                                 if a.startswith("-v"))


def _problem(tmp_path, robot="../robots/planar_2r.yaml", scene_text=None, start="[0.0, 0.0]",
             goal="[2.5, -0.5]", name="p.yaml"):
    (tmp_path / "robots").mkdir(exist_ok=True)
    (tmp_path / "robots/planar_2r.yaml").write_text((ROOT / "configs/robots/planar_2r.yaml").read_text())
    (tmp_path / "robots/planar_3r.yaml").write_text((ROOT / "configs/robots/planar_3r.yaml").read_text())
    probs = tmp_path / "problems"
    probs.mkdir(exist_ok=True)
    (tmp_path / "scenes").mkdir(exist_ok=True)
    scene_text = scene_text or "obstacles:\n  - {type: box, min: [-0.3, 0.5], max: [0.3, 0.8]}\n"
    (tmp_path / "scenes/s.yaml").write_text(scene_text)
    p = probs / name
    p.write_text(f"robot: {robot}\nscene: ../scenes/s.yaml\nstart: {start}\ngoal: {goal}\n")
    return p


def _assert_one_line_error(code, err, *needles):
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def test_unknown_robot_lists_valid_names(tmp_path, capsys):
    p = _problem(tmp_path, robot="pandaa")
    code, _, err = run(["check", p], capsys)
    _assert_one_line_error(code, err, "pandaa", "panda_collision")


def test_missing_problem_file(tmp_path, capsys):
    code, _, err = run(["check", tmp_path / "nope.yaml"], capsys)
    _assert_one_line_error(code, err, "nope.yaml")


def test_malformed_yaml(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("robot: [unclosed\nscene: x\n")
    code, _, err = run(["check", p], capsys)
    _assert_one_line_error(code, err, "bad.yaml")


def test_unknown_obstacle_type(tmp_path, capsys):
    p = _problem(tmp_path, scene_text="obstacles:\n  - {type: pyramid, position: [0, 1]}\n")
    code, _, err = run(["check", p], capsys)
    _assert_one_line_error(code, err, "s.yaml", "obstacles[0]", "pyramid")


def test_negative_size(tmp_path, capsys):
    p = _problem(tmp_path, scene_text="obstacles:\n  - {type: box, size: [0.2, -0.1], position: [0, 1]}\n")
    code, _, err = run(["check", p], capsys)
    _assert_one_line_error(code, err, "s.yaml", "obstacles[0]")


def test_configuration_of_wrong_length(capsys):
    code, _, err = run(["check", SEED, "--q", "0.1", "0.2", "0.3"], capsys)
    _assert_one_line_error(code, err, "--q", "2 joints")


def test_configuration_with_nan(capsys):
    code, _, err = run(["check", SEED, "--q", "nan", "0.2"], capsys)
    _assert_one_line_error(code, err, "--q", "NaN")


def test_start_outside_joint_limits(tmp_path, capsys):
    p = _problem(tmp_path, robot="../robots/planar_3r.yaml", start="[0.0, 5.0, 0.0]",
                 goal="[0.0, 0.0, 0.0]")
    code, _, err = run(["check", p], capsys)
    _assert_one_line_error(code, err, "p.yaml", "start")


def test_console_script_runs_as_a_process():
    r = subprocess.run([sys.executable, "-m", "cspace_ompl.cli", "check", SEED, "--q", "1.5707963",
                        "0", "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and json.loads(r.stdout)["in_collision"] is True
    r = subprocess.run([sys.executable, "-m", "cspace_ompl.cli", "check", SEED, "--q", "1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.stderr


# ------------------------------------------------------------------------------ maps and plans
def test_build_cells_show_as_documented(tmp_path, capsys):
    m, c, png = tmp_path / "m.npz", tmp_path / "c.npz", tmp_path / "m.png"
    code, out, _ = run(["build", SEED, "--method", "grid", "--resolution", "32", "--out", m, "-q"],
                       capsys)
    assert code == 0 and "grid map" in out and m.is_file()
    assert not Path(str(m) + ".partial").exists()
    code, out, _ = run(["cells", m, "--out", c], capsys)
    assert code == 0
    with np.load(c, allow_pickle=False) as z:
        assert z["lower"].shape == (1024, 2) and z["upper"].dtype == np.float64
        assert z["label"].dtype == np.uint8 and set(np.unique(z["label"])) <= {0, 1, 2}
        assert list(z["joint_names"]) == ["joint1", "joint2"]
    code, out, _ = run(["show", m, "--problem", SEED, "--out", png], capsys)
    assert code == 0 and png.stat().st_size > 10_000


def test_map_for_another_problem_is_refused(tmp_path, capsys):
    m = tmp_path / "m.npz"
    assert run(["build", SEED, "--method", "grid", "--resolution", "8", "--out", m, "-q"], capsys)[0] == 0
    other = str(ROOT / "configs/problems/narrow_2r.yaml")
    code, _, err = run(["plan", other, "--map", m, "--no-plot"], capsys)
    _assert_one_line_error(code, err, f"{m}: built for another scene")
    code, _, err = run(["show", m, "--problem", other, "--out", tmp_path / "m.png"], capsys)
    _assert_one_line_error(code, err, f"{m}: built for another scene")


def test_plan_then_verify(tmp_path, capsys):
    path = tmp_path / "p.json"
    code, out, _ = run(["plan", SEED, "--out", path, "--no-plot", "-q"], capsys)
    assert code == 0 and "CERTIFIED" in out
    doc = json.loads(path.read_text())
    assert doc["joint_names"] == ["joint1", "joint2"] and doc["certified"] is True
    code, out, _ = run(["verify", SEED, "--path", path], capsys)
    assert code == 0 and out.startswith("certified")


def test_verify_rejects_a_path_through_a_thin_plate(tmp_path, capsys):
    """A 2 mm plate that a discrete check at 0.05 rad misses (tests/test_segment.py)."""
    p = _problem(tmp_path, scene_text="obstacles:\n  - {type: box, min: [1.3, 0.019], max: [1.6, 0.021]}\n",
                 start="[-0.5, 0.0]", goal="[0.5, 0.0]")
    path = tmp_path / "thin.json"
    path.write_text(json.dumps({"joint_names": ["joint1", "joint2"],
                                "waypoints": [[-0.5, 0.0], [0.5, 0.0]]}))
    code, out, _ = run(["verify", p, "--path", path], capsys)
    assert code == 1
    assert "segment 0" in out and "configuration in collision" in out


def test_unsolvable_problem_says_so_plainly(capsys):
    enclosed = str(ROOT / "configs/problems/enclosed_2r.yaml")
    code, out, _ = run(["plan", enclosed, "--time", "0.5", "--no-plot", "-q"], capsys)
    assert code == 1 and "no path in the inner approximation" in out


def test_start_in_collision_is_a_clear_error(tmp_path, capsys):
    p = _problem(tmp_path, start="[1.5707963, 0.0]")
    code, _, err = run(["plan", p, "--no-plot", "-q"], capsys)
    _assert_one_line_error(code, err, "start")


# ------------------------------------------------------------------------------ first run
def test_plan_by_name_from_any_folder_says_where_it_put_things(tmp_path, monkeypatch, capsys):
    """A bundled problem by name, or none (seed_2r), from an empty folder: the first run builds
    the map and saves it in the cache, the second loads it; the picture's absolute path."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(cache))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code, out, _ = run(["plan", "seed_2r", "--resolution", "32"], capsys)
    assert code == 0 and "CERTIFIED" in out
    (cached,) = cache.glob("*.npz")
    assert f"map: built fresh and saved in the cache: {cached}" in out
    picture = work / "seed_2r_plan.png"
    assert f"picture -> {picture}" in out and picture.stat().st_size > 10_000
    code, out, _ = run(["plan", "--resolution", "32", "--no-plot"], capsys)
    assert code == 0 and f"map: loaded from the cache: {cached}" in out
    code, out, _ = run(["plan", "three_link", "--no-plot"], capsys)
    assert code == 0 and "map: lazy, refined while planning" in out
    code, out, _ = run(["plan", "--approx", "exact", "--no-plot"], capsys)
    assert code == 0 and "map: none" in out


def test_plan_help_names_the_cache_folder_and_its_variable(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "$CSPACE_OMPL_CACHE" in out and "~/.cache/cspace_ompl" in out
    from cspace_ompl.maps.selection import CACHE_ENV

    assert CACHE_ENV == "CSPACE_OMPL_CACHE"


def test_optimize_reaches_the_planner(capsys):
    code, out, err = run(["plan", "--planner", "RRTstar", "--optimize", "--time", "0.3",
                          "--no-plot", "--json"], capsys)
    assert code == 0 and json.loads(out)["optimize"] is True and "note:" not in err
    code, out, err = run(["plan", "--optimize", "--time", "0.3", "--no-plot", "--json"], capsys)
    assert code == 0 and "note: RRTConnect does not optimize" in err


def _planar_arm(tmp_path, links: int) -> Path:
    (tmp_path / f"arm{links}.yaml").write_text(
        f"type: planar_arm\nlinks: {[0.3] * links}\nradius: 0.0\n")
    (tmp_path / "s.yaml").write_text("obstacles:\n  - {type: box, min: [0.5, 0.5], max: [0.7, 0.7]}\n")
    p = tmp_path / f"p{links}.yaml"
    p.write_text(f"robot: arm{links}.yaml\nscene: s.yaml\n")
    return p


def test_build_refuses_a_grid_over_five_joints_without_force(tmp_path, capsys):
    p = _planar_arm(tmp_path, 5)
    out = tmp_path / "m.npz"
    code, _, err = run(["build", p, "--method", "grid", "--resolution", "2", "--out", out], capsys)
    _assert_one_line_error(code, err, "--method", "uniform grid over 5 joints", "32 cells",
                           "--method tree", "--method covering", "--force")
    assert not out.exists()
    code, _, _ = run(["build", p, "--method", "grid", "--resolution", "2", "--out", out,
                      "--force"], capsys)
    assert code == 0 and out.is_file()
    code, _, err = run(["build", p, "--method", "tree", "--out", out], capsys)
    _assert_one_line_error(code, err, "without a query budget", "--budget")


def test_build_refuses_hours_of_work_with_the_predicted_time(tmp_path, capsys):
    out = tmp_path / "m.npz"
    code, _, err = run(["build", SEED, "--resolution", "200000", "--out", out], capsys)
    _assert_one_line_error(code, err, "4e+10 distance queries, about ", "--method tree",
                           "--force")
    assert not out.exists() and not Path(str(out) + ".partial").exists()


def test_cells_and_show_work_from_another_folder(tmp_path, monkeypatch, capsys):
    """The map records its problem by absolute path: built with a relative path, used from
    elsewhere without naming the problem."""
    p = _problem(tmp_path)
    monkeypatch.chdir(p.parent)
    assert run(["build", p.name, "--resolution", "8", "--out", "m.npz"], capsys)[0] == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    m = p.parent / "m.npz"
    assert run(["cells", m, "--out", "c.npz"], capsys)[0] == 0
    assert run(["show", m, "--out", "m.png"], capsys)[0] == 0 and Path("m.png").is_file()


def test_verify_degenerate_paths(tmp_path, capsys):
    """One waypoint (free: certified; in collision: exit 1), out of the limits (exit 2 naming
    the file and the waypoint)."""
    def path_file(name, waypoints, joints=("joint1", "joint2")):
        f = tmp_path / name
        f.write_text(json.dumps({"joint_names": list(joints), "waypoints": waypoints}))
        return f

    code, out, _ = run(["verify", SEED, "--path", path_file("one.json", [[2.4, 0.3]])], capsys)
    assert code == 0 and "single waypoint is collision-free" in out
    code, out, _ = run(["verify", SEED, "--path", path_file("hit.json", [[1.5707963, 0.0]])],
                       capsys)
    assert code == 1 and "the single waypoint" in out and "Traceback" not in out
    three = str(ROOT / "configs/problems/three_link.yaml")
    bad = path_file("out.json", [[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]], ("joint1", "joint2", "joint3"))
    code, _, err = run(["verify", three, "--path", bad], capsys)
    _assert_one_line_error(code, err, f"{bad}: waypoints[1]", "joint2", "outside its limits")
