"""Reading configuration files and validating their fields, shared by every loader.

Every reader here either returns a clean Python value or raises
:class:`~cspace_ompl.errors.ConfigError` naming the file and the dotted field, so that no loader
lets a ``KeyError``, ``TypeError``, ``UnicodeDecodeError`` or parser exception escape:

* :func:`read_text` / :func:`read_yaml`: a file that exists, is not a directory, is UTF-8 text
  (a UTF-8 byte-order mark is dropped; UTF-16/32 and binary data are refused), is not empty and
  (for YAML) parses into a mapping with no key given twice.
* :func:`number`, :func:`positive`, :func:`nonnegative`, :func:`integer`, :func:`boolean`,
  :func:`string`, :func:`mapping`, :func:`sequence`, :func:`vector`, :func:`name_list`,
  :func:`check_keys`, :func:`unit_quaternion`: one field each. Numbers are finite ``int`` /
  ``float`` (never a bool, never a string); booleans are YAML ``true`` / ``false`` only (the
  strings ``"false"`` or ``"no"`` are refused, not read as true).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError

Quat = tuple[float, float, float, float]

log = logging.getLogger(__name__)


# ====================================================================== files
def read_text(path: str | Path) -> str:
    """The UTF-8 text of ``path``; ConfigError for a missing file, a directory, unreadable or
    binary data, UTF-16/32 text or invalid UTF-8."""
    p = Path(path)
    src = str(p)
    if p.is_dir():
        raise ConfigError(src, "", "is a directory, expected a file")
    if not p.is_file():
        raise ConfigError(src, "", "file not found")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(src, "", f"cannot read file ({exc.strerror or exc})") from exc
    return decode_text(src, data)


def decode_text(src: str, data: bytes) -> str:
    """``data`` decoded as UTF-8 (BOM dropped); ConfigError naming ``src`` otherwise."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ConfigError(src, "", "UTF-16 or UTF-32 text; save the file as UTF-8")
    if b"\x00" in data:
        raise ConfigError(src, "", "binary data (NUL bytes), expected a UTF-8 text file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(src, "", f"not UTF-8 text (invalid byte at offset {exc.start})") from exc
    return text[1:] if text.startswith("\ufeff") else text


# The base is chosen at run time (the C loader where PyYAML was built with it): mypy cannot see it.
class _StrictLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """PyYAML's safe loader, refusing a mapping key given twice (PyYAML keeps the last one)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                    seen.add(key)
                except TypeError:  # unhashable key: PyYAML reports it below
                    continue
                if dup:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"found duplicate key {key!r}", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def parse_yaml(src: str, text: str) -> Any:
    """Parse YAML text (any document, possibly None); ConfigError naming ``src`` on failure."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ConfigError(src, where, f"malformed YAML ({problem})") from exc
    except (ValueError, OverflowError, TypeError, RecursionError) as exc:
        # PyYAML's constructors raise these for values such as the timestamp 2020-13-45.
        raise ConfigError(src, "", f"malformed YAML ({type(exc).__name__}: {exc})") from exc


def read_yaml(path: str | Path) -> dict:
    """The top-level mapping of a YAML file (see :func:`read_text` for what is refused)."""
    src = str(path)
    doc = parse_yaml(src, read_text(path))
    if doc is None:
        raise ConfigError(src, "", "empty file, expected a YAML mapping")
    if not isinstance(doc, dict):
        raise ConfigError(src, "", f"expected a YAML mapping at the top level, got a "
                                   f"{_kind(doc)}")
    return doc


def _kind(v: Any) -> str:
    return {list: "list", str: "string", int: "number", float: "number", bool: "boolean"}.get(
        type(v), type(v).__name__)


@contextlib.contextmanager
def parser_stderr() -> Iterator[list[str]]:
    """Collect what C++ parsers underneath (urdfdom, assimp) print on file descriptor 2.

    Yields a list that holds the captured lines afterwards, so that a failure can fold the
    parser's own first message into one ConfigError line instead of leaving several lines of
    C++ diagnostics on the terminal. Successful parses log the lines at debug level.
    """
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out = tmp.read().decode("utf-8", "replace")
            lines.extend(ln.strip() for ln in out.splitlines() if ln.strip())
            for ln in lines:
                log.debug("parser: %s", ln)


# ====================================================================== scalars
def number(src: Any, name: str, v: Any) -> float:
    """A finite number (int or float, not a bool or a string)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(str(src), name, f"expected a finite number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:  # an int too large for a float
        raise ConfigError(str(src), name, f"expected a finite number, got {v!r}") from None
    if not math.isfinite(x):
        raise ConfigError(str(src), name, f"expected a finite number, got {v!r}")
    return x


def positive(src: Any, name: str, v: Any) -> float:
    x = number(src, name, v)
    if x <= 0:
        raise ConfigError(str(src), name, f"must be positive, got {x:g}")
    return x


def nonnegative(src: Any, name: str, v: Any) -> float:
    x = number(src, name, v)
    if x < 0:
        raise ConfigError(str(src), name, f"must be non-negative, got {x:g}")
    return x


def integer(src: Any, name: str, v: Any, lo: int | None = None, hi: int | None = None) -> int:
    """An int (not a bool, not a float) within [lo, hi] where given."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(str(src), name, f"expected an integer, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f"[{'' if lo is None else lo}, {'' if hi is None else hi}]"
        raise ConfigError(str(src), name, f"must lie in {rng}, got {v}")
    return v


def boolean(src: Any, name: str, v: Any) -> bool:
    """YAML ``true`` or ``false``; strings such as "false" or "no" are refused, not read as true."""
    if not isinstance(v, bool):
        hint = " (write true or false without quotes)" if isinstance(v, str) else ""
        raise ConfigError(str(src), name, f"expected true or false, got {v!r}{hint}")
    return v


def string(src: Any, name: str, v: Any, *, allow_empty: bool = False) -> str:
    if not isinstance(v, str) or (not v and not allow_empty):
        want = "a string" if allow_empty else "a non-empty string"
        raise ConfigError(str(src), name, f"expected {want}, got {v!r}")
    return v


def mapping(src: Any, name: str, v: Any, what: str = "a mapping") -> Mapping:
    if not isinstance(v, Mapping):
        raise ConfigError(str(src), name, f"expected {what}, got {v!r}")
    return v


def sequence(src: Any, name: str, v: Any, what: str = "a list") -> list:
    if not isinstance(v, list):
        raise ConfigError(str(src), name, f"expected {what}, got {v!r}")
    return v


def require(src: Any, item: Mapping, pre: str, key: str, needs: str) -> Any:
    """``item[key]``, or ConfigError ``<pre>.<key>: missing (<needs>)``."""
    if key not in item or item[key] is None:
        raise ConfigError(str(src), f"{pre}.{key}" if pre else key, f"missing ({needs})")
    return item[key]


# ====================================================================== compound values
def vector(src: Any, name: str, v: Any, lengths: tuple[int, ...]) -> tuple[float, ...]:
    """A list of finite numbers whose length is one of ``lengths``."""
    want = " or ".join(str(n) for n in lengths)
    if not isinstance(v, (list, tuple)):
        raise ConfigError(str(src), name, f"expected a list of {want} numbers, got {v!r}")
    if len(v) not in lengths:
        raise ConfigError(str(src), name, f"expected {want} numbers, got {len(v)}")
    return tuple(number(src, f"{name}[{k}]", x) for k, x in enumerate(v))


def interval(src: Any, name: str, v: Any) -> tuple[float, float]:
    """A pair [lower, upper] of finite numbers with lower < upper."""
    lo, hi = vector(src, name, v, (2,))
    if not lo < hi:
        raise ConfigError(str(src), name, f"lower bound must be below upper bound, got [{lo:g}, "
                                          f"{hi:g}]")
    return lo, hi


def name_list(src: Any, name: str, v: Any, what: str = "a list of names") -> tuple[str, ...]:
    """A list of non-empty strings, none repeated."""
    items = sequence(src, name, v, what)
    out: list[str] = []
    for k, x in enumerate(items):
        s = string(src, f"{name}[{k}]", x)
        if s in out:
            raise ConfigError(str(src), f"{name}[{k}]", f"{s!r} is listed twice "
                                                        f"(also {name}[{out.index(s)}])")
        out.append(s)
    return tuple(out)


def check_keys(src: Any, pre: str, item: Mapping, valid: Iterable[str]) -> None:
    """Refuse a key of ``item`` that is not in ``valid`` (naming it and the valid ones)."""
    valid = tuple(valid)
    for key in item:
        if key not in valid:
            where = f"{pre}.{key}" if pre else str(key)
            raise ConfigError(str(src), where, f"unknown field; valid: {', '.join(valid)}")


def unit_quaternion(src: Any, name: str, q: tuple[float, ...]) -> Quat:
    """(x, y, z, w) divided by its norm, sign chosen so that w >= 0 (equal rotations compare and
    hash equal). Refused: a zero (norm < 1e-9) quaternion, or one whose squared norm overflows."""
    sq = sum(c * c for c in q)
    if not math.isfinite(sq):
        raise ConfigError(str(src), name, f"quaternion {list(q)} is too large (its norm overflows)")
    norm = math.sqrt(sq)
    if norm < 1e-9:
        raise ConfigError(str(src), name, f"cannot normalise quaternion {list(q)} "
                                          f"(norm {norm:.3g})")
    x, y, z, w = (c / norm for c in q)
    return (x, y, z, w) if w >= 0 else (-x, -y, -z, -w)
