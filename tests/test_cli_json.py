"""``--json``: every command prints exactly one JSON object on stdout that validates against
the published schema (cspace_ompl/schemas/cli-output.schema.json, docs/cli.md), in standard
JSON (no NaN, no Infinity), with the exit code it reports."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from cspace_ompl.cli import main
from cspace_ompl.reports import SCHEMA, SCHEMA_VERSION, load_schema, to_json

ROOT = Path(__file__).resolve().parents[1]
SEED = str(ROOT / "configs/problems/seed_2r.yaml")
MBM = Path("/work/shared/mbm/panda")


@pytest.fixture(scope="module")
def validator():
    schema = load_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _strict_json(text: str):
    """Parse refusing NaN / Infinity (which Python's json would accept)."""
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def run_json(argv, capsys, validator, expect_code=None):
    code = main([str(a) for a in argv] + ["--json"])
    out, _ = capsys.readouterr()
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1, out[:2000]
    doc = _strict_json(lines[0])
    errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.path))
    assert not errors, [f"{list(e.path)}: {e.message[:300]}" for e in errors]
    assert doc["schema"] == SCHEMA and doc["schema_version"] == SCHEMA_VERSION
    assert doc["exit_code"] == code
    if expect_code is not None:
        assert code == expect_code
    return doc


def test_every_command_validates(tmp_path, monkeypatch, capsys, validator):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path / "cache"))
    doc = run_json(["check", SEED], capsys, validator, 0)
    assert doc["in_collision"] is False and [c["name"] for c in doc["configurations"]] == \
        ["start", "goal"]
    doc = run_json(["check", SEED, "--q", "1.5707963", "0"], capsys, validator, 1)
    assert doc["in_collision"] is True and doc["configurations"][0]["distance"] < 0
    np.save(tmp_path / "Q.npy", np.array([[2.4, 0.3], [1.5707963, 0.0]]))
    doc = run_json(["check", SEED, "--q-file", "Q.npy", "--out", "R.npz"], capsys, validator, 1)
    assert doc["count"] == 2 and doc["collision_count"] == 1 and doc["configurations"] == []

    doc = run_json(["build", SEED, "--resolution", "16", "--out", "m.npz"], capsys, validator, 0)
    assert doc["map"]["path"] == str(tmp_path / "m.npz") and doc["map"]["cells"] == 256
    assert doc["estimate"]["queries"] == 256
    doc = run_json(["cells", "m.npz", "--out", "c.npz"], capsys, validator, 0)
    assert doc["cells"] == 256 == doc["free"] + doc["occupied"] + doc["unknown"]

    doc = run_json(["plan", SEED, "--out", "p.json"], capsys, validator, 0)
    assert doc["found"] and doc["verification"]["certified"] and doc["map"]["origin"] == "built"
    assert Path(doc["picture"]).is_file() and doc["out"] == str(tmp_path / "p.json")
    assert len(doc["path"]) == doc["verification"]["waypoints"]
    doc = run_json(["plan", SEED, "--no-plot", "--map", "m.npz", "--approx", "outer"], capsys,
                   validator)
    assert doc["map"]["origin"] == "file" and doc["picture"] is None
    doc = run_json(["verify", SEED, "--path", "p.json"], capsys, validator, 0)
    assert doc["certified"] and doc["segments"] == doc["waypoints"] - 1

    doc = run_json(["problems"], capsys, validator, 0)
    assert doc["default"] == "seed_2r" and "seed_2r" in [p["name"] for p in doc["problems"]]


def test_negative_answers_use_null_for_what_is_not_finite(tmp_path, capsys, validator):
    """No path: length is NaN in the library, null here; the run says exit code 1."""
    doc = run_json(["plan", ROOT / "configs/problems/enclosed_2r.yaml", "--time", "0.2",
                    "--no-plot"], capsys, validator, 1)
    assert doc["found"] is False and doc["length"] is None and doc["path"] is None
    assert doc["verification"]["reason"] == "no path"
    thin = tmp_path / "thin.json"
    thin.write_text(json.dumps({"joint_names": ["joint1", "joint2"],
                                "waypoints": [[2.4, 0.3], [-0.7, -0.5]]}))
    doc = run_json(["verify", SEED, "--path", thin], capsys, validator, 1)
    assert doc["certified"] is False and doc["first_bad_segment"] == 0


def test_errors_are_reports_too(tmp_path, capsys, validator):
    doc = run_json(["plan", "--time", "-1"], capsys, validator, 2)
    assert doc["ok"] is False and doc["error"]["type"] == "UsageError"
    assert "--time" in doc["error"]["message"]
    doc = run_json(["check", tmp_path / "nope.yaml"], capsys, validator, 2)
    assert doc["error"]["type"] == "ConfigError" and "nope.yaml" in doc["error"]["message"]
    doc = run_json(["cells", tmp_path / "nope.npz", "--out", tmp_path / "c.npz"], capsys,
                   validator, 2)
    assert doc["error"]["type"] == "MapFileError"


def test_bench_completeness(tmp_path, capsys, validator):
    doc = run_json(["bench", "completeness", SEED, "--resolutions", "16", "--trials", "1",
                    "--time", "0.2", "--approx", "inner", "--out", tmp_path / "r.csv"], capsys,
                   validator, 0)
    assert doc["benchmark"] == "completeness" and len(doc["rows"]) >= 1
    assert set(doc["rows"][0]) <= set(doc["columns"])


@pytest.mark.skipif(not (MBM / "table_pick_panda").is_dir(), reason="MotionBenchMaker set absent")
def test_bench_mbm(tmp_path, capsys, validator):
    doc = run_json(["bench", "mbm", MBM / "table_pick_panda", "--limit", "1", "--time", "0.5",
                    "--approx", "exact", "--out", tmp_path / "r.csv"], capsys, validator, 0)
    assert doc["benchmark"] == "mbm" and doc["rows"]


def test_to_json_never_writes_nan_or_infinity():
    text = to_json({"a": float("nan"), "b": [float("inf"), -float("inf"), 1.5],
                    "c": np.float64("nan"), "d": np.array([1.0, np.inf])})
    assert not re.search(r"NaN|Infinity", text)
    assert _strict_json(text) == {"a": None, "b": [None, None, 1.5], "c": None, "d": [1.0, None]}


def test_the_schema_is_packaged_and_documented():
    from cspace_ompl.reports import SCHEMA_FILE

    assert SCHEMA_FILE.is_file() and SCHEMA_FILE.is_relative_to(ROOT / "cspace_ompl")
    doc = (ROOT / "docs" / "cli.md").read_text()
    for command in load_schema()["$defs"]:
        if command not in ("envelope", "problem", "closest", "configuration", "map",
                           "verification", "error"):
            assert f"### `{command}`" in doc, command
