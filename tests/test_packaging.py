"""`pip install .` gives a working tool: the bundled robots, scenes and problems and the report
schema are package data (the globs in pyproject.toml cover every file), and a problem is found by
name. (The whole path, a fresh virtualenv and `cspace-ompl plan` in an empty folder, is what
tests/test_docs.py runs from an empty folder with the installed package.)"""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

import pytest

from cspace_ompl.errors import ConfigError
from cspace_ompl.examples import (DATA_DIR, DEFAULT_PROBLEM, examples, problem_names, problem_path,
                                  resolve_problem)

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cspace_ompl"


def test_package_data_globs_cover_every_data_file():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["cspace_ompl"]
    files = [p.relative_to(PACKAGE).as_posix() for folder in ("data", "schemas")
             for p in (PACKAGE / folder).rglob("*") if p.is_file()]
    assert len(files) > 15
    missed = [f for f in files if not any(fnmatch.fnmatch(f, g) for g in globs)]
    assert missed == []


def test_configs_is_the_bundled_folder():
    assert (ROOT / "configs").resolve() == DATA_DIR == PACKAGE / "data"


def test_every_bundled_problem_loads_by_name():
    from cspace_ompl.problem import load_problem

    names = problem_names()
    assert DEFAULT_PROBLEM in names
    for e in examples():
        problem = load_problem(problem_path(e.name))
        assert problem.name == e.name and e.summary.endswith(".")
        assert problem.start is not None and problem.goal is not None


def test_unknown_name_lists_the_bundled_ones():
    with pytest.raises(ConfigError, match="bundled: .*seed_2r"):
        problem_path("seed_3r")
    with pytest.raises(ConfigError, match="no such file"):
        resolve_problem("seed_3r")


def test_a_local_file_wins_over_a_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_problem("seed_2r") == problem_path("seed_2r")
    (tmp_path / "seed_2r").write_text("robot: x\n")
    assert resolve_problem("seed_2r") == Path("seed_2r")
    assert resolve_problem("sub/seed_2r.yaml") == Path("sub/seed_2r.yaml")  # a path: as given
