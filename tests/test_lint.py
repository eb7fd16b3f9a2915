"""The linter and the type checker pass on the paths pyproject.toml configures.

``ruff check`` reads ``[tool.ruff]`` (the whole repository, tests included); ``mypy`` reads
``[tool.mypy]`` (``files``: the package and the scripts). Both are in the ``dev`` extras; the
tests skip, saying so, only where a tool is not installed.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(tool: str, *args: str) -> None:
    if importlib.util.find_spec(tool) is None:
        pytest.skip(f"{tool} is not installed (pip install -e '.[dev]')")
    proc = subprocess.run([sys.executable, "-m", tool, *args], cwd=ROOT, capture_output=True,
                          text=True)
    command = " ".join((tool, *args))
    assert proc.returncode == 0, f"{command} failed:\n{proc.stdout}{proc.stderr}"


def test_ruff() -> None:
    _run("ruff", "check", "--no-cache", ".")


def test_mypy() -> None:
    # A cold run takes about a minute; the cache (.mypy_cache) makes the next ones take seconds.
    _run("mypy")
