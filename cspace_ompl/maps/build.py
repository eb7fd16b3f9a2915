"""Building maps: one entry point for every map kind, resumable from checkpoints.

:func:`build_map` makes the certifier (exact distance + displacement bound), starts the map, and
calls ``build_step`` in chunks of a fraction of a second each. With ``checkpoint`` set it writes
the partial map there every few seconds (atomically, ``provenance["complete"] = False``), on
Ctrl-C (then re-raises), and once more when the build completes; ``resume=True`` continues from
that file. Every map kind's build is deterministic in the order of its work, so a resumed build
equals an uninterrupted one bit for bit.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from ..errors import ConfigError, MapMismatch
from .base import CertifiedMap
from .cells import make_certifier
from .io import _jsonable, load_map, provenance_for, save_map
from .registry import map_class

logger = logging.getLogger(__name__)

#: Seconds between two checkpoint writes.
CHECKPOINT_EVERY = 5.0

#: Target duration [s] of one build_step call (sets the chunk size adaptively).
STEP_SECONDS = 0.25

#: Builds shorter than this [s] show no progress bar.
PROGRESS_AFTER = 2.0


# ============================================================================ progress bar
class ProgressBar:
    """A one-line progress bar on a stream (stderr): done/total, rate and ETA.

    Nothing is shown before ``after`` seconds; on a terminal the line is redrawn with ``\\r`` at
    most five times a second, elsewhere a plain line is written every ten seconds.
    """

    def __init__(self, label: str, unit: str = "queries", stream: TextIO | None = None,
                 after: float = PROGRESS_AFTER, enabled: bool = True) -> None:
        self.label, self.unit = label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.after = after
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.start_done: int | None = None
        self.last = 0.0
        self.shown = False
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, done: int, total: int, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.start_done is None:
            self.start_done = done
        if now - self.t0 < self.after and not (force and self.shown):
            return
        if not force and now - self.last < (0.2 if self.tty else 10.0):
            return
        self.last = now
        elapsed = max(now - self.t0, 1e-9)
        rate = (done - self.start_done) / elapsed
        frac = done / total if total else 1.0
        eta = (total - done) / rate if rate > 0 and total >= done else math.inf
        width = 24
        fill = int(round(width * min(max(frac, 0.0), 1.0)))
        bar = "#" * fill + "." * (width - fill)
        line = (f"{self.label} [{bar}] {100 * frac:5.1f}% {done}/{total} {self.unit} "
                f"{rate:,.0f}/s ETA {_fmt_seconds(eta)}")
        if self.tty:
            self.stream.write("\r" + line + "\033[K")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.shown = True

    def close(self, done: int, total: int) -> None:
        if self.shown:
            self.update(done, total, force=True)
            if self.tty:
                self.stream.write("\n")
                self.stream.flush()


def _fmt_seconds(s: float) -> str:
    if not math.isfinite(s):
        return "--:--"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m:02d}:{sec:02d}"


# ============================================================================ building
def build_map(robot, scene, *, method: str = "grid", resolution=None, r_min: float | None = None,
              samples: int | None = None, budget: int | None = None, bound: str = "link",
              backend: str | None = None, seed: int = 0, progress: bool = True,
              checkpoint: str | Path | None = None, resume: bool = False,
              checkpoint_every: float = CHECKPOINT_EVERY, chunk: int | None = None) -> CertifiedMap:
    """Build a certified map of a robot's C-space in a scene.

    Args:
        robot, scene: What to map.
        method: A map kind (:mod:`cspace_ompl.maps.registry`): ``"grid"`` (uniform grid),
            ``"tree"`` (adaptive cell tree) or ``"covering"`` (sample covering).
        resolution: Grid cells per joint (int or one per joint); for trees the initial resolution.
        r_min: Tree: weighted cell radius sum_j w_j delta_j [m] below which an UNKNOWN cell is not split.
        samples: Covering: number of samples.
        budget: Tree / covering: distance-query budget.
        bound: Displacement bound kind: ``"global"``, ``"joint"`` or ``"link"``.
        backend: Distance backend (None: the robot's default).
        seed: Random seed (coverings).
        progress: Show a progress bar on stderr for builds longer than ~2 s.
        checkpoint: File for periodic partial maps (atomic writes).
        resume: Continue from ``checkpoint`` when it exists (it must be for the same robot, scene
            and parameters: otherwise :class:`MapMismatch`).
        checkpoint_every: Seconds between checkpoint writes.
        chunk: Distance queries per ``build_step`` call (default: adaptive, ~0.25 s per call).

    Returns:
        The complete map; ``map.provenance`` is its provenance (``complete`` True).
    """
    from ..distance import default_backend_name

    cls = map_class(method)
    backend = backend or default_backend_name(robot)
    params = cls.build_params(robot, resolution=resolution, r_min=r_min, samples=samples,
                              budget=budget, seed=seed)
    prov = provenance_for(robot, scene, method, params, bound, backend)
    checkpoint = Path(checkpoint) if checkpoint is not None else None

    m: CertifiedMap | None = None
    if resume and checkpoint is not None and checkpoint.is_file():
        m = load_map(checkpoint, robot=robot, scene=scene, backend=backend)
        _check_same_build(m.provenance, prov)
        logger.info("resuming %s build from %s (%s of %s done)", method, checkpoint,
                    *m.build_progress())
    elif resume and checkpoint is not None:
        logger.info("no checkpoint at %s: starting a new build", checkpoint)
    if m is None:
        m = cls.from_params(make_certifier(robot, scene, bound, backend), params)

    bar = ProgressBar(f"{method} {robot.name}", enabled=progress)
    step = int(chunk) if chunk else 256
    last_save = time.monotonic()
    done = False
    try:
        while True:
            t = time.monotonic()
            done = m.build_step(step)
            dt = time.monotonic() - t
            d, total = m.build_progress()
            bar.update(d, total)
            if done:
                break
            if not chunk:
                # Aim at STEP_SECONDS per call (results do not depend on the chunking).
                scale = STEP_SECONDS / dt if dt > 1e-4 else 4.0
                step = int(min(max(step * min(max(scale, 0.25), 4.0), 16), 1 << 16))
            if checkpoint is not None and time.monotonic() - last_save >= checkpoint_every:
                _save_checkpoint(m, checkpoint, prov, complete=False)
                last_save = time.monotonic()
    except KeyboardInterrupt:
        if checkpoint is not None:
            _save_checkpoint(m, checkpoint, prov, complete=False)
            logger.info("build interrupted: partial map saved to %s (resume with resume=True)",
                           checkpoint)
        raise
    finally:
        bar.close(*m.build_progress())
    prov = dict(prov, complete=True)
    if checkpoint is not None:
        _save_checkpoint(m, checkpoint, prov, complete=True)
    m.provenance = prov
    return m


def _save_checkpoint(m: CertifiedMap, path: Path, prov: dict, complete: bool) -> None:
    save_map(m, path, dict(prov, complete=complete), compress=complete)


def _build_key(prov: dict) -> dict:
    return {k: prov.get(k) for k in ("method", "params", "bound", "backend")}


def _check_same_build(found: dict, expected: dict) -> None:
    """A checkpoint may only be resumed by the same method, parameters, bound and backend."""
    want = json.loads(json.dumps(_build_key(expected), sort_keys=True))
    got = json.loads(json.dumps(_build_key(found), sort_keys=True))
    if want != got:
        raise MapMismatch("build parameters", json.dumps(want, sort_keys=True),
                          json.dumps(got, sort_keys=True))


__all__ = ["CHECKPOINT_EVERY", "ProgressBar", "build_map"]
