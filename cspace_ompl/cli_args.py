"""Argument parsing for ``cspace-ompl``: an argparse parser whose errors are one line, a help
formatter that shows every default, and typed values that state their valid range.

Every numeric option is parsed by a :class:`Number`: NaN, infinities, values outside the range
and text that is not a number are refused at parse time with the valid range in the message
(``error: cspace-ompl plan: --time: expected a number > 0 [s], got '-1'``), so nothing is
silently replaced by a default and no work starts on a value that cannot be used.
"""

from __future__ import annotations

import argparse
import math
import re
import textwrap
from dataclasses import dataclass
from typing import NoReturn

__all__ = ["Formatter", "Number", "OneLineParser", "SEED", "UsageError", "discrete_or_step",
           "joint_pair"]


class UsageError(Exception):
    """A command line argparse refuses (the CLI prints it as one ``error:`` line, exit 2)."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise :class:`UsageError` with a one-line message
    ``<prog>: <option>: <what is wrong>`` instead of printing the usage and exiting."""

    def error(self, message: str) -> NoReturn:
        text = re.sub(r"^argument ([^:]+): ", lambda m: m.group(1).split("/")[-1] + ": ", message)
        raise UsageError(f"{self.prog}: {text}")


class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` after every option whose default is a value; options whose
    default is None or a flag's False say in their own help text what happens without them.
    Descriptions and epilogs are wrapped paragraph by paragraph (blank lines between them),
    except paragraphs with indented lines (tables), which are kept as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        blocks = []
        for block in text.split("\n\n"):
            lines = block.splitlines()
            if any(line.startswith("  ") for line in lines):
                blocks.append("\n".join(indent + line for line in lines))
            else:
                blocks.append(textwrap.fill(" ".join(lines), width, initial_indent=indent,
                                            subsequent_indent=indent))
        return "\n\n".join(blocks)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False or isinstance(
                action, (argparse._VersionAction, argparse._HelpAction)):
            return action.help
        return super()._get_help_string(action)


@dataclass(frozen=True)
class Number:
    """An argparse ``type``: a finite int or float within ``[low, high]`` (``low_open``: > low).

    Attributes:
        kind: ``int`` (a whole number written without a decimal point) or ``float``.
        low, high: The bounds (None: unbounded).
        low_open: The lower bound is excluded (``> 0``).
        unit: Shown after the range (``[s]``, ``[rad]``).
    """

    kind: type = float
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    unit: str = ""

    def describe(self) -> str:
        what = "a whole number" if self.kind is int else "a number"
        lo_op = ">" if self.low_open else ">="
        if self.low is not None and self.high is not None:
            rng = f" in [{self.low:g}, {self.high:g}]" if not self.low_open else \
                f" in ({self.low:g}, {self.high:g}]"
        elif self.low is not None:
            rng = f" {lo_op} {self.low:g}"
        elif self.high is not None:
            rng = f" <= {self.high:g}"
        else:
            rng = ""
        return what + rng + (f" {self.unit}" if self.unit else "")

    def __call__(self, text: str) -> int | float:
        bad = argparse.ArgumentTypeError(f"expected {self.describe()}, got {text!r}")
        try:
            value = int(text, 10) if self.kind is int else float(text)
        except (TypeError, ValueError):
            raise bad from None
        if not math.isfinite(value):
            raise bad
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise bad
        if self.high is not None and value > self.high:
            raise bad
        return value


#: Random seeds: what numpy and OMPL (which is given seed + 1) both accept, with room for the
#: benchmark's seed + trial.
SEED = Number(int, 0, 2 ** 31 - 1)


def joint_pair(text: str) -> tuple[int, int]:
    """``"0,1"`` -> (0, 1): two different joint indices >= 0 (the CLI's ``--dims``)."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        dims = tuple(int(p, 10) for p in parts)
    except ValueError:
        dims = ()
    if len(dims) != 2 or dims[0] == dims[1] or min(dims) < 0:
        raise argparse.ArgumentTypeError(
            f"expected two different joint indices >= 0 separated by a comma (0,1), got {text!r}")
    return dims


def discrete_or_step(text: str) -> str | float:
    """``"discrete"``, or a step > 0 [rad] (the CLI's ``bench mbm --baseline``)."""
    if text == "discrete":
        return text
    try:
        return Number(float, 0, low_open=True, unit="[rad]")(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected 'discrete' or a step > 0 [rad], got {text!r}") from None
