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


def test_readme_names_the_two_commands_near_the_top():
    """Each of the two commands sets up and runs: the main job, and the tests."""
    head = README[: README.index("## What it does")]
    assert '```bash\npip install -e ".[dev]" && cspace-ompl plan\n```' in head
    assert '```bash\npip install -e ".[dev]" && pytest\n```' in head
    assert "CSPACE_OMPL_CACHE" in head


def test_ci_runs_the_readme_setup_and_test_commands():
    ci = (ROOT / ".ci/run").read_text()
    assert 'pip install -e ".[dev]"' in ci and "\npytest" in ci


def test_drop_in_example_runs(monkeypatch, capsys):
    block = next(b for b in _blocks("python") if "install(ss, problem" in b)
    monkeypatch.chdir(ROOT)
    exec(compile(block, "README.md drop-in example", "exec"), {"__name__": "__readme__"})
    assert "certified" in capsys.readouterr().out


def test_main_job_runs_as_documented(tmp_path):
    """`cspace-ompl plan` from an empty folder: map, inner plan, verification, picture there."""
    work = tmp_path / "empty"
    work.mkdir()
    env = {**__import__("os").environ, "CSPACE_OMPL_CACHE": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-m", "cspace_ompl", "plan"], cwd=work, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    picture = work / "seed_2r_plan.png"
    assert "CERTIFIED" in r.stdout and picture.is_file() and picture.stat().st_size > 10_000
    assert f"picture -> {picture}" in r.stdout and "built fresh and saved in the cache" in r.stdout
    assert r.stderr == ""
    # second run loads the cached map instead of building it again
    r2 = subprocess.run([sys.executable, "-m", "cspace_ompl", "plan", "--no-plot"], cwd=work,
                        env=env, capture_output=True, text=True, timeout=300)
    assert r2.returncode == 0 and "CERTIFIED" in r2.stdout and "loaded from the cache" in r2.stdout
    assert any((tmp_path / "cache").rglob("*.npz"))


def test_documented_check_command(tmp_path):
    """In collision: exit code 1 (README: 0 free, 1 in collision, 2 bad input)."""
    assert "cspace-ompl check seed_2r --q 1.5707963 0\n" in README
    r = subprocess.run([sys.executable, "-m", "cspace_ompl", "check", "seed_2r", "--q",
                        "1.5707963", "0"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1 and "COLLISION" in r.stdout
    r = subprocess.run([sys.executable, "-m", "cspace_ompl", "check",
                        "configs/problems/seed_2r.yaml"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "free" in r.stdout
