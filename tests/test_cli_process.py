"""The command line as a process: a quiet exit (no nanobind leak report), OMPL's log level left
as the caller set it, and SIGTERM handled like Ctrl-C (a build saves its checkpoint and says
--resume; nothing temporary is left behind)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SEED = str(ROOT / "configs/problems/seed_2r.yaml")


def _python(code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "CSPACE_OMPL_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("motion", ["'certified'", "'discrete'", "0.05"])
def test_no_leak_report_at_interpreter_exit_after_planning(tmp_path, motion):
    """The discrete motion validator held its SpaceInformation, which holds the validator: a
    cycle through C++ that Python's collector cannot break, reported by nanobind at exit."""
    r = _python("from cspace_ompl import load_problem\nfrom cspace_ompl.planning import plan\n"
                f"p = load_problem({SEED!r})\n"
                "for approx in ('inner', 'exact', 'outer'):\n"
                f"    assert plan(p, approx=approx, motion={motion}, time=1.0).found\n", tmp_path)
    assert r.returncode == 0, r.stderr
    assert "leaked" not in r.stderr, r.stderr[:2000]


def test_no_leak_report_after_the_cli_and_after_pytest(tmp_path):
    env = {**os.environ, "CSPACE_OMPL_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "cspace_ompl", "plan", "--no-plot", "--simplify"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stderr == "", r.stderr[:2000]
    # a test that plans with discrete motions (it leaked before the fix)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        str(ROOT / "tests" / "test_planning.py"), "-k", "discrete_motions"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:]
    assert "leaked" not in r.stdout + r.stderr, (r.stdout + r.stderr)[-3000:]


@pytest.mark.parametrize("level", ["LOG_DEBUG", "LOG_INFO", "LOG_WARN", "LOG_NONE"])
def test_plan_leaves_the_callers_ompl_log_level_alone(level):
    from ompl import util as ou

    from cspace_ompl.cli import main
    from cspace_ompl.planning import plan
    from cspace_ompl.problem import load_problem

    before = ou.getLogLevel()
    try:
        ou.setLogLevel(getattr(ou, level))
        plan(load_problem(SEED), time=1.0)
        assert ou.getLogLevel() == getattr(ou, level)
        assert main(["plan", SEED, "--no-plot", "-q"]) == 0  # the CLI sets its own, then restores
        assert ou.getLogLevel() == getattr(ou, level)
    finally:
        ou.setLogLevel(before)


def test_sigterm_saves_the_checkpoint_and_says_resume(tmp_path):
    """SIGTERM in the middle of a build: exit 143, the checkpoint on disk, the message names
    --resume, no temporary file; the same command with --resume finishes the map."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = tmp_path / "m.npz"
    argv = [sys.executable, "-m", "cspace_ompl", "build", str(ROOT / "configs/problems/three_link.yaml"),
            "--resolution", "150", "--workers", "1", "--out", str(out)]  # ~8 s: a bar shows
    p = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    first = p.stderr.readline()  # the progress bar's first line: the build is under way
    assert first.startswith("grid "), first
    p.send_signal(signal.SIGTERM)
    stdout, rest = p.communicate(timeout=120)
    err = first + rest
    assert p.returncode == 143, err
    assert f"partial map saved to {out}.partial" in err and "--resume" in err
    assert "Traceback" not in err
    assert Path(f"{out}.partial").is_file() and not out.exists()
    assert not [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]
    r = subprocess.run(argv + ["--resume", "-q"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.is_file() and not Path(f"{out}.partial").exists()
    with np.load(out, allow_pickle=False) as z:
        assert int(z["next_cell"]) == 150 ** 3
