"""docs/bounds.md is generated from the proofs in the docstrings, and cites only the repository."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROOF_FILES = ("cspace_ompl/bounds.py", "cspace_ompl/segment.py", "docs/bounds.md")


def _generator():
    spec = importlib.util.spec_from_file_location("make_bounds_doc", ROOT / "scripts/make_bounds_doc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_page_is_the_generated_one():
    """Edit the docstrings, then run `python scripts/make_bounds_doc.py`."""
    gen = _generator()
    assert gen.DOC == ROOT / "docs/bounds.md"
    assert gen.DOC.read_text() == gen.render()
    assert gen.main(["--check"]) == 0


def test_proofs_cite_only_the_repository():
    """No citation of documents outside the repository (a lesson, its errata, issue numbers);
    every file the page names exists."""
    outside = re.compile(r"errata|lesson|the seed'?s?\b|DEVELOPERS|\bissues?\s*#?\d", re.I)
    for name in PROOF_FILES:
        text = (ROOT / name).read_text()
        found = [m.group(0) for m in outside.finditer(text)]
        assert not found, (name, found)
    page = (ROOT / "docs/bounds.md").read_text()
    paths = set(re.findall(r"[\w./]+\.(?:py|yaml|md)\b", page))
    assert "cspace_ompl/segment.py" in paths
    missing = [p for p in paths if not ((ROOT / p).exists() or (ROOT / "cspace_ompl" / p).exists())]
    assert not missing, missing
