"""Atomic file writes, and checks of output paths before any work is done.

A write goes to a temporary file in the target's directory, is flushed and fsynced, then
``os.replace``-d onto the target: a reader never sees a half-written file, only the old content
or the new one. The temporary file is named ``.<target name>.<pid>.<random>.tmp``; it is removed
when the write fails or is interrupted (Ctrl-C, SIGTERM through the CLI's handler), and a write
to the same target later removes the ones a killed process (SIGKILL, power loss) left behind:
those whose process no longer runs.

:func:`check_output_path` refuses, before a long build or a planning run, an output path that
could never be written: an existing directory, a path under a regular file, a folder without
write permission, or (for pictures) an extension the plotting backend cannot write.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .errors import ConfigError

__all__ = ["atomic_save_npz", "atomic_savefig", "atomic_write_bytes", "atomic_write_text",
           "check_output_path", "remove_stale_temporaries"]

_SUFFIX = ".tmp"


def _prefix(path: Path) -> str:
    return f".{path.name}."


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporary files that interrupted writes of ``path`` left behind: those named
    ``.<name>.<pid>.<random>.tmp`` whose process ``pid`` no longer runs (a running process may be
    writing ``path`` right now, and its file is left alone). Returns the files removed."""
    path = Path(path)
    prefix = _prefix(path)
    removed: list[Path] = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        if not (name.startswith(prefix) and name.endswith(_SUFFIX)):
            continue
        pid_text = name[len(prefix):-len(_SUFFIX)].split(".", 1)[0]
        if not pid_text.isdigit() or _pid_alive(int(pid_text)):
            continue
        try:
            os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


def _atomic(path: Path, write: Callable[[BinaryIO], Any]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    fd, tmp = tempfile.mkstemp(prefix=f"{_prefix(path)}{os.getpid()}.", suffix=_SUFFIX,
                               dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    _atomic(path, lambda f: f.write(text.encode("utf-8")))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    _atomic(path, lambda f: f.write(data))


def atomic_save_npz(path: Path, *, compress: bool = False, **arrays: Any) -> None:
    """``np.savez`` (or ``savez_compressed``) to ``path`` atomically (no ``.npz`` appended)."""
    save = np.savez_compressed if compress else np.savez
    _atomic(path, lambda f: save(f, **arrays))


def atomic_savefig(fig: Any, path: Path, **kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` atomically, in the format its extension names."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or None
    _atomic(path, lambda f: fig.savefig(f, format=fmt, **kwargs))
    return path


def check_output_path(path: str | os.PathLike, field: str,
                      suffixes: Iterable[str] | None = None) -> Path:
    """Refuse an output path that cannot be written, before any work is done.

    Args:
        path: The file to be written (created with its missing folders).
        field: The option that named it (``--out``), for the message.
        suffixes: Allowed extensions without the dot (``png``, ...), or None for any.

    Returns:
        ``path`` as a :class:`Path`.

    Raises:
        ConfigError: ``path: field: why``: an existing directory, a path under a regular file
            (or anything else that is not a folder), a folder that cannot be written, or an
            extension not in ``suffixes``.
    """
    p = Path(path)
    where = str(p)
    if p.is_dir():
        raise ConfigError(where, field, "is an existing directory; give a file name")
    if suffixes is not None:
        allowed = sorted({s.lower() for s in suffixes})
        ext = p.suffix.lstrip(".").lower()
        if ext not in allowed:
            raise ConfigError(where, field, f"unsupported extension {p.suffix or '(none)'!r}; "
                              f"valid: {', '.join('.' + s for s in allowed)}")
    parent = p.parent
    while not parent.exists():
        if parent.is_symlink():
            raise ConfigError(where, field, f"{parent} is a broken link")
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(where, field, f"{parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(where, field, f"cannot write into {parent} (permission denied)")
    return p
