"""What a result file records about how it was produced: machine, library versions, command."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import shlex
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..versions import library_versions

__all__ = ["command_line", "cpu_model", "machine_info", "provenance"]


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or ``platform.processor()`` elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, str]:
    """Host name, core count, CPU model, OS."""
    return {
        "host": socket.gethostname(),
        "nproc": str(os.cpu_count() or 0),
        "cpu": cpu_model(),
        "os": f"{platform.system()} {platform.release()}",
    }


def provenance(command: str | None = None, **extra: Any) -> dict[str, str]:
    """Everything a result file records about how it was produced.

    Library versions come from :func:`cspace_ompl.versions.library_versions` as ``version.<key>``
    entries (``unknown`` for a library that is not installed).

    Args:
        command: The command line that produced the file (default: this process's argv).
        **extra: More ``key: value`` entries (problem file, content hashes, parameters).
    """
    if command is None:
        command = " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name, *sys.argv[1:]])
    out = {"date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
           "command": command}
    out.update(machine_info())
    out.update({f"version.{k}": v or "unknown" for k, v in library_versions().items()})
    out.update({k: str(v) for k, v in extra.items()})
    return out


def command_line(words: Sequence[str], options: Sequence[tuple[str, Any]]) -> str:
    """A shell command from positional words and ``(--option, value)`` pairs (None values left out,
    ``True`` as a bare flag), quoted for a POSIX shell."""
    out = [shlex.quote(str(w)) for w in words]
    for opt, val in options:
        if val is None or val is False:
            continue
        out.append(opt if val is True else f"{opt} {shlex.quote(str(val))}")
    return " ".join(out)
