"""Atomic writes leave nothing behind: not on failure, not after a killed process (the next
write of the same file removes what it left), and pictures are written the same way."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cspace_ompl.errors import ConfigError
from cspace_ompl.io_util import (atomic_savefig, atomic_write_text, check_output_path,
                                 remove_stale_temporaries)

ROOT = Path(__file__).resolve().parents[1]


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_killed_write_is_cleaned_up_by_the_next_write(tmp_path):
    target = tmp_path / "m.npz"
    dead = tmp_path / f".m.npz.{_dead_pid()}.abc123.tmp"
    alive = tmp_path / f".m.npz.{os.getpid()}.def456.tmp"  # a write in progress: left alone
    other = tmp_path / f".other.npz.{_dead_pid()}.x.tmp"  # another file's: left alone
    for p in (dead, alive, other):
        p.write_bytes(b"half a file")
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"
    assert not dead.exists() and alive.exists() and other.exists()
    assert remove_stale_temporaries(tmp_path / "other.npz") == [other]


def test_sigkill_mid_write_then_next_run(tmp_path):
    """A process killed (SIGKILL) while writing leaves its temporary file; the next write of
    the same path removes it, and the target is whole."""
    code = ("import sys, time\nfrom pathlib import Path\nfrom cspace_ompl.io_util import _atomic\n"
            "def slow(f):\n    f.write(b'partial'); f.flush(); print('writing', flush=True); "
            "time.sleep(60)\n_atomic(Path(sys.argv[1]), slow)\n")
    target = tmp_path / "out.txt"
    p = subprocess.Popen([sys.executable, "-c", code, str(target)], stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == "writing"
    p.kill()
    p.wait()
    left = [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]
    assert len(left) == 1 and not target.exists()
    atomic_write_text(target, "whole\n")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["out.txt"]


def test_pictures_are_written_atomically(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().plot([0, 1], [0, 1])
    out = tmp_path / "p.png"
    atomic_savefig(fig, out)
    before = out.read_bytes()
    assert before.startswith(b"\x89PNG")

    def broken(self, f, **kwargs):
        f.write(b"\x89PNG half a picture")
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(OSError, match="simulated"):
        atomic_savefig(fig, out)
    assert out.read_bytes() == before
    assert sorted(q.name for q in tmp_path.iterdir()) == ["p.png"]


def test_the_extension_chooses_the_format(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot()
    assert atomic_savefig(fig, tmp_path / "p.svg").read_text().lstrip().startswith("<?xml")
    assert atomic_savefig(fig, tmp_path / "p.pdf").read_bytes().startswith(b"%PDF")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_a_folder_without_write_permission_is_refused(tmp_path):  # pragma: no cover - as root
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ConfigError, match="permission denied"):
            check_output_path(ro / "x.npz", "--out")
    finally:
        ro.chmod(0o700)


def test_missing_folders_are_fine(tmp_path):
    assert check_output_path(tmp_path / "a" / "b" / "c.npz", "--out") == tmp_path / "a/b/c.npz"
