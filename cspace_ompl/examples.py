"""The bundled example robots, scenes and problems (package data in ``cspace_ompl/data/``).

They install with the package, so a problem can be named instead of given as a path:
``cspace-ompl plan seed_2r``, or from Python::

    from cspace_ompl import load_problem
    from cspace_ompl.examples import problem_path

    problem = load_problem(problem_path("seed_2r"))

In a source checkout ``configs/`` is a link to the same folder, so the paths the documentation
and the tests use (``configs/problems/seed_2r.yaml``) name these very files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError

#: The folder of the bundled files: ``robots/``, ``scenes/`` and ``problems/``.
DATA_DIR = Path(__file__).resolve().parent / "data"

#: The problem ``cspace-ompl plan`` solves when given none: the seed lesson's 2R arm.
DEFAULT_PROBLEM = "seed_2r"

__all__ = ["DATA_DIR", "DEFAULT_PROBLEM", "Example", "examples", "problem_names", "problem_path",
           "resolve_problem"]


@dataclass(frozen=True)
class Example:
    """A bundled problem.

    Attributes:
        name: Its name (the file's stem), e.g. ``seed_2r``.
        path: Its YAML file.
        summary: The first sentence of the file's leading comment ("" when there is none).
    """

    name: str
    path: Path
    summary: str


def problem_names() -> list[str]:
    """Names of the bundled problems, sorted."""
    return sorted(p.stem for p in (DATA_DIR / "problems").glob("*.yaml"))


def problem_path(name: str) -> Path:
    """The file of the bundled problem ``name`` (``.yaml`` optional).

    Raises:
        ConfigError: No bundled problem has that name (the message lists the names).
    """
    stem = name[:-5] if name.endswith(".yaml") else name
    if stem in problem_names():
        return DATA_DIR / "problems" / f"{stem}.yaml"
    raise ConfigError(name, "", "no such file, and no bundled problem of that name; bundled: "
                      f"{', '.join(problem_names())} (cspace-ompl problems)")


def resolve_problem(spec: str | Path) -> Path:
    """A problem argument as a file: an existing path as given, else a bundled problem's file.

    A path that exists always wins over a bundled name, so a local ``seed_2r.yaml`` is read
    rather than the bundled one.

    Raises:
        ConfigError: Neither a file (or directory: the loader then says what is wrong with it)
            nor a bundled problem's name.
    """
    p = Path(spec)
    if p.exists() or p.is_symlink() or len(p.parts) != 1:
        return p
    return problem_path(str(spec))


def _summary(path: Path) -> str:
    """The first sentence of a YAML file's leading ``#`` comment block."""
    words: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        words.append(line.lstrip("#").strip())
    text = " ".join(w for w in words if w)
    end = text.find(". ")
    return text if end < 0 else text[:end + 1]


def examples() -> list[Example]:
    """Every bundled problem with its summary, sorted by name."""
    return [Example(name, problem_path(name), _summary(problem_path(name)))
            for name in problem_names()]
