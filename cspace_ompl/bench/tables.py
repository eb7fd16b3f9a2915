"""Result tables: CSV files with a provenance header, fixed-width text and markdown tables.

A result CSV is a header of ``# key: value`` comment lines (:func:`cspace_ompl.bench.provenance`)
above an ordinary CSV header and one line per row; read it with :func:`read_results_csv` or
``pandas.read_csv(path, comment="#")``. Rows read back hold strings, so the cell helpers here
(:func:`to_float`, :func:`truthy`, ...) accept both the values a sweep returns and their CSV text.
"""

from __future__ import annotations

import csv
import io
import math
import os
import statistics
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..io_util import atomic_write_text

__all__ = ["cell", "csv_text", "finite_median", "markdown_table", "percent", "read_results_csv",
           "seconds", "text_table", "to_float", "truthy", "write_csv", "yes_no"]


# ---------------------------------------------------------------------------------- values
def to_float(v: Any) -> float:
    """``v`` as a float; nan for None, an empty string or anything else that is not a number."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def truthy(v: Any) -> bool:
    """A flag of a row: ``bool(v)``, or for CSV text one of ``1``, ``True``, ``true``, ``yes``."""
    if isinstance(v, str):
        return v.strip() in ("1", "True", "true", "yes")
    return bool(v)


def finite_median(xs: Iterable[Any]) -> float:
    """The median of the values that are not None or nan (nan when none is left)."""
    vals = [float(x) for x in xs if x is not None and not math.isnan(float(x))]
    return float(statistics.median(vals)) if vals else math.nan


# ---------------------------------------------------------------------------------- CSV
def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        return f"{v:.6g}"
    if isinstance(v, (np.floating,)):
        return _csv_value(float(v))
    if isinstance(v, (np.integer,)):
        return str(int(v))
    return str(v)


def csv_text(rows: Sequence[dict[str, Any]], columns: Sequence[str],
             meta: dict[str, str] | None = None) -> str:
    """The CSV text: ``# key: value`` provenance lines, the header, one line per row."""
    buf = io.StringIO()
    for k, v in (meta or {}).items():
        buf.write(f"# {k}: {str(v).replace(chr(10), ' ')}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_csv_value(r.get(c)) for c in columns])
    return buf.getvalue()


def write_csv(path: str | os.PathLike, rows: Sequence[dict[str, Any]], columns: Sequence[str],
              meta: dict[str, str] | None = None) -> None:
    """Write rows atomically (see :func:`csv_text`)."""
    atomic_write_text(Path(path), csv_text(rows, columns, meta))


def read_results_csv(path: str | os.PathLike) -> tuple[dict[str, str], list[dict[str, str]]]:
    """Read a result CSV: ``(provenance, rows)``, values as strings."""
    meta: dict[str, str] = {}
    body: list[str] = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if line.startswith("#"):
                k, _, v = line[1:].strip().partition(":")
                meta[k.strip()] = v.strip()
            else:
                body.append(line)
    return meta, list(csv.DictReader(body))


# ---------------------------------------------------------------------------------- tables
def cell(v: Any) -> str:
    """A table cell: ``-`` for None or nan, 3 significant digits for a float."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.3g}"
    return str(v)


def yes_no(v: Any) -> str:
    """``yes`` / ``no`` for a flag, ``-`` when it is missing."""
    return "-" if v in (None, "") else ("yes" if truthy(v) else "no")


def percent(v: Any) -> str:
    """A fraction as a whole percentage (``-`` when it is not a number)."""
    x = to_float(v)
    return "-" if math.isnan(x) else f"{x:.0%}"


def seconds(v: Any) -> str:
    """A duration [s]: milliseconds below one second, else seconds (``-`` when not a number)."""
    x = to_float(v)
    return "-" if math.isnan(x) else (f"{x * 1000:.0f} ms" if x < 1 else f"{x:.2f} s")


def _numeric(s: str) -> bool:
    try:
        float(s.rstrip("%").replace(" ms", "").replace(" s", ""))
        return True
    except ValueError:
        return False


def text_table(header: Sequence[str], body: Sequence[Sequence[Any]]) -> str:
    """A fixed-width text table (right-aligned numbers)."""
    cells = [[str(h) for h in header]] + [[cell(v) for v in r] for r in body]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = []
    for k, r in enumerate(cells):
        lines.append("  ".join(c.rjust(w) if k and _numeric(c) else c.ljust(w)
                               for c, w in zip(r, widths)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(header: Sequence[str], body: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |",
             "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in body]
    return "\n".join(lines)
