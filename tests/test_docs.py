"""The README is a contract: its commands and its Python example run as documented."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_readme_names_the_three_commands_near_the_top():
    head = README[: README.index("## What it does")]
    assert 'pip install -e ".[dev]"' in head
    assert "cspace-ompl plan configs/problems/seed_2r.yaml" in head
    assert "\npytest\n" in head


def test_ci_runs_the_readme_setup_and_test_commands():
    ci = (ROOT / ".ci/run").read_text()
    assert 'pip install -e ".[dev]"' in ci and "\npytest" in ci


def test_drop_in_example_runs(monkeypatch, capsys):
    block = next(b for b in _blocks("python") if "install(ss, problem" in b)
    monkeypatch.chdir(ROOT)
    exec(compile(block, "README.md drop-in example", "exec"), {"__name__": "__readme__"})
    assert "certified" in capsys.readouterr().out


def test_main_job_runs_as_documented(tmp_path):
    """`cspace-ompl plan configs/problems/seed_2r.yaml`: map, inner plan, verification, picture."""
    picture = ROOT / "seed_2r_plan.png"
    picture.unlink(missing_ok=True)
    env = {**__import__("os").environ, "CSPACE_OMPL_CACHE": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-m", "cspace_ompl.cli", "plan",
                        "configs/problems/seed_2r.yaml"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "CERTIFIED" in r.stdout and picture.is_file() and picture.stat().st_size > 10_000
    picture.unlink()
    # second run loads the cached map instead of building it again
    r2 = subprocess.run([sys.executable, "-m", "cspace_ompl.cli", "plan",
                         "configs/problems/seed_2r.yaml", "--no-plot"], cwd=ROOT, env=env,
                        capture_output=True, text=True, timeout=300)
    assert r2.returncode == 0 and "CERTIFIED" in r2.stdout
    assert any((tmp_path / "cache").rglob("*.npz"))


def test_documented_check_command():
    r = subprocess.run([sys.executable, "-m", "cspace_ompl.cli", "check",
                        "configs/problems/seed_2r.yaml", "--q", "1.5707963", "0"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "COLLISION" in r.stdout
