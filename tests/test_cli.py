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
    code, out, _ = run(["check", SEED, "--q", "1.5707963", "0", "--json"], capsys)
    assert code == 0
    r = json.loads(out)
    assert set(r) >= {"in_collision", "distance", "closest"}
    assert r["in_collision"] is True and r["distance"] < 0
    from cspace_ompl.problem import load_problem

    first_box = load_problem(SEED).scene.obstacles[0].name
    assert r["closest"]["other"] == first_box and r["closest"]["link"] == "link1"
    code, out, _ = run(["check", SEED, "--q", "1.5707963", "0"], capsys)
    assert code == 0 and "COLLISION" in out and first_box in out


def test_check_start_and_goal_by_default(capsys):
    code, out, _ = run(["check", SEED], capsys)
    assert code == 0 and "start" in out and "goal" in out and "COLLISION" not in out


def test_check_q_file_writes_named_arrays(tmp_path, capsys):
    Q = np.array([[1.5707963, 0.0], [0.0, 0.0], [-1.0, 0.5]])
    np.save(tmp_path / "Q.npy", Q)
    code, _, _ = run(["check", SEED, "--q-file", tmp_path / "Q.npy", "--out", tmp_path / "R.npz"],
                     capsys)
    assert code == 0
    with np.load(tmp_path / "R.npz", allow_pickle=False) as z:
        assert z["distance"].shape == (3,) and z["in_collision"].shape == (3,)
        assert bool(z["in_collision"][0]) and z["distance"][0] < 0


@pytest.mark.parametrize("cmd", [[], ["check"], ["build"], ["cells"], ["show"], ["plan"], ["verify"],
                                 ["bench"], ["bench", "completeness"], ["bench", "mbm"]])
def test_help_explains_itself(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main(cmd + ["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "usage:" in out and len(out.splitlines()) > 3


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
    assert r.returncode == 0 and json.loads(r.stdout)["in_collision"] is True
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
    _assert_one_line_error(code, err, "scene")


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
