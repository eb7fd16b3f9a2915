"""Machine-readable reports: the JSON objects ``cspace-ompl ... --json`` prints.

One JSON object per command run, with a fixed envelope and a documented, versioned schema
(``cspace_ompl/schemas/cli-output.schema.json``, JSON Schema 2020-12; prose in docs/cli.md):

* ``schema`` = :data:`SCHEMA` and ``schema_version`` = :data:`SCHEMA_VERSION`;
* ``command`` (``check``, ``build``, ``cells``, ``plan``, ``verify``, ``bench``, ``problems``);
* ``ok``: False only for an error report (:func:`error_report`), which then has ``error``;
* ``exit_code``: the exit code of the command (0, 1 or 2; see docs/cli.md);
* ``cspace_ompl_version``.

Standard JSON only: every non-finite number becomes ``null`` (:func:`to_json`), whose meaning
each field documents (an infinite distance: no pair to measure). ``schema_version`` changes when
a field is removed, renamed or changes type; fields may be added within a version (readers
ignore fields they do not know).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SCHEMA", "SCHEMA_FILE", "SCHEMA_VERSION", "envelope", "error_report", "finite",
           "load_schema", "map_summary", "problem_summary", "to_json", "verification_summary"]

#: Name of the report format.
SCHEMA = "cspace_ompl.cli"

#: Version of the report format (see the module docstring for when it changes).
SCHEMA_VERSION = 1

#: The JSON Schema of every report.
SCHEMA_FILE = Path(__file__).resolve().parent / "schemas" / "cli-output.schema.json"


def finite(x: Any) -> float | None:
    """``x`` as a float, or None when it is None, NaN or infinite."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _plain(value: Any) -> Any:
    """JSON values from numpy scalars and arrays, tuples, paths; non-finite floats -> None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return str(value)


def to_json(doc: Mapping[str, Any]) -> str:
    """``doc`` as one line of standard JSON (no NaN, no Infinity: they become null)."""
    return json.dumps(_plain(doc), allow_nan=False, sort_keys=False)


def envelope(command: str, exit_code: int, **fields: Any) -> dict[str, Any]:
    """A report: the envelope of the module docstring, then ``fields``."""
    from . import __version__

    return {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "command": command, "ok": True,
            "exit_code": int(exit_code), "cspace_ompl_version": __version__, **fields}


def error_report(command: str | None, exc: BaseException, exit_code: int) -> dict[str, Any]:
    """The report of a command that failed: ``ok`` False, ``error`` {``type``, ``message``}."""
    doc = envelope(command or "", exit_code, error={"type": type(exc).__name__,
                                                    "message": str(exc)})
    doc["ok"] = False
    return doc


def problem_summary(problem: Any) -> dict[str, Any]:
    """``{name, path (absolute), hash, robot, joints}`` of a problem."""
    source = getattr(problem, "source", "") or ""
    return {"name": problem.name, "path": str(Path(source).resolve()) if source else None,
            "hash": problem.content_hash(), "robot": problem.robot.name,
            "joints": list(problem.robot.joint_names)}


def map_summary(m: Any, path: str | Path | None) -> dict[str, Any]:
    """``{kind, path, hash, resolution, joints, free, occupied, unknown, queries, cells}`` of a
    map: fractions of the planning box's volume, distance queries spent, leaf cells."""
    v = m.volume_fractions()
    return {"kind": m.kind, "path": None if path is None else str(Path(path).resolve()),
            "hash": m.content_hash(), "resolution": m.describe_resolution(),
            "joints": list(m.robot.joint_names), "free": v.free, "occupied": v.occupied,
            "unknown": v.unknown, "queries": int(v.queries), "cells": int(len(m.leaves()[2]))}


def verification_summary(v: Any, waypoints: int) -> dict[str, Any]:
    """``{certified, waypoints, segments, first_bad_segment, collision_at, queries, reason}`` of
    a :class:`~cspace_ompl.planning.VerifyResult` of a path of ``waypoints`` waypoints."""
    return {"certified": bool(v.certified), "waypoints": int(waypoints),
            "segments": max(0, int(waypoints) - 1),
            "first_bad_segment": None if v.first_bad_segment is None else int(v.first_bad_segment),
            "collision_at": None if v.collision_at is None else
            [float(x) for x in np.asarray(v.collision_at).reshape(-1)],
            "queries": int(v.queries), "reason": str(getattr(v.reason, "value", v.reason))}


def load_schema() -> dict[str, Any]:
    """The JSON Schema of the reports (:data:`SCHEMA_FILE`)."""
    return json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))


def rows_for_json(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Benchmark rows as JSON objects (numbers stay numbers, NaN -> null)."""
    return [_plain(dict(r)) for r in rows]
