"""Building maps: one entry point for every map kind, resumable from checkpoints.

:func:`build_map` makes the certifier (exact distance + displacement bound), starts the map, and
calls ``build_step`` in chunks of a fraction of a second each. With ``checkpoint`` set it writes
the partial map there every few seconds (atomically, ``provenance["complete"] = False``), on
Ctrl-C (then re-raises), and once more when the build completes; ``resume=True`` continues from
that file. Every map kind's build is deterministic in the order of its work, so a resumed build
equals an uninterrupted one bit for bit. With ``parallel`` a grid's cells and a covering's rounds
are certified on a Dask cluster instead (:mod:`cspace_ompl.maps.parallel_build`), with the same
result.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import TextIO

from ..errors import ConfigError, MapMismatch
from ..parallel import SERIAL, Parallel, dask_client
from ..problem_spec import ProblemSpec
from .base import CertifiedMap
from .cells import make_certifier
from .covering import SampleCovering
from .grid import UniformGrid
from .io import load_map, provenance_for, save_map
from .registry import map_class

logger = logging.getLogger(__name__)

#: Seconds between two checkpoint writes.
CHECKPOINT_EVERY = 5.0

#: ... and at least this many times the duration of the last write.
CHECKPOINT_COST = 20.0

#: Target duration [s] of one build_step call (sets the chunk size adaptively).
STEP_SECONDS = 0.25

#: Builds shorter than this [s] show no progress bar.
PROGRESS_AFTER = 2.0

#: An automatic parallel build (``Parallel(workers=None)``) first builds serially this long [s].
PROBE_SECONDS = 1.0

#: ... and goes parallel when the rest would take longer than this [s] serially (starting local
#: workers, each importing cspace_ompl and rebuilding the problem, costs ~2 s on 2 cores).
PARALLEL_AFTER = 5.0

#: Grid cells certified here before a parallel build starts, to size its blocks.
CELL_PROBE = 256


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
        speed = f"{rate:,.0f}" if rate >= 10 else f"{rate:.2g}"
        eta = (total - done) / rate if rate > 0 and total >= done else math.inf
        width = 24
        fill = int(round(width * min(max(frac, 0.0), 1.0)))
        bar = "#" * fill + "." * (width - fill)
        line = (f"{self.label} [{bar}] {100 * frac:5.1f}% {done}/{total} {self.unit} "
                f"{speed}/s ETA {_fmt_seconds(eta)}")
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
              checkpoint_every: float = CHECKPOINT_EVERY, chunk: int | None = None,
              parallel: Parallel | None = None, spec: ProblemSpec | None = None,
              provenance: dict | None = None) -> CertifiedMap:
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
        progress: Show a progress bar on stderr for builds longer than ~2 s (parallel builds:
            from the start, over a grid's blocks).
        checkpoint: File for periodic partial maps (atomic writes).
        resume: Continue from ``checkpoint`` when it exists (it must be for the same robot, scene
            and parameters: otherwise :class:`MapMismatch`).
        checkpoint_every: Seconds between checkpoint writes, and at least CHECKPOINT_COST times
            the last write's duration (0: after every step).
        chunk: Distance queries per ``build_step`` call (default: adaptive, ~0.25 s per call).
        parallel: Where a grid's cells are certified (:class:`cspace_ompl.parallel.Parallel`):
            None or ``workers=1``: here, serially; ``workers=N`` or ``scheduler=ADDRESS``: in
            blocks on a Dask cluster (:mod:`cspace_ompl.maps.parallel_build`); ``workers=None``
            (automatic): serially for the first :data:`PROBE_SECONDS`, then on one local worker
            per core when the rest would take longer than :data:`PARALLEL_AFTER` seconds.
            Coverings go parallel round by round (each round's candidates split over the
            workers); trees are always built serially. The map is the same bit for bit.
        spec: The problem's definition (:class:`cspace_ompl.problem_spec.ProblemSpec`), which
            the workers of a parallel build rebuild the robot and scene from; required when the
            build goes parallel.
        provenance: More entries for the map's provenance (the CLI records the problem file),
            written into the checkpoints too (so the completed checkpoint is the map file).

    Returns:
        The complete map; ``map.provenance`` is its provenance (``complete`` True).

    Raises:
        ConfigError: A parallel build (``workers`` or ``scheduler`` given) without ``spec``.
        SchedulerUnreachable: No Dask scheduler at ``parallel.scheduler``.
    """
    from ..distance import default_backend_name

    cls = map_class(method)
    backend = backend or default_backend_name(robot)
    params = cls.build_params(robot, resolution=resolution, r_min=r_min, samples=samples,
                              budget=budget, seed=seed)
    prov = dict(provenance_for(robot, scene, method, params, bound, backend), **(provenance or {}))
    saver = _Checkpoints(Path(checkpoint) if checkpoint is not None else None, prov,
                         checkpoint_every)

    m: CertifiedMap | None = None
    if resume and saver.path is not None and saver.path.is_file():
        m = load_map(saver.path, robot=robot, scene=scene, backend=backend)
        _check_same_build(m.provenance, prov)
        logger.info("resuming %s build from %s (%s of %s done)", method, saver.path,
                    *m.build_progress())
    elif resume and saver.path is not None:
        logger.info("no checkpoint at %s: starting a new build", saver.path)
    if m is None:
        m = cls.from_params(make_certifier(robot, scene, bound, backend), params)

    parallel = parallel if parallel is not None else SERIAL
    runner = _build_blocks if isinstance(m, UniformGrid) else (
        _build_rounds if isinstance(m, SampleCovering) else None)
    if not parallel.serial and runner is None:
        logger.info("%s maps are built serially (see cspace_ompl.maps.parallel_build)", method)
        parallel = SERIAL
    if not parallel.serial and spec is None:
        if not parallel.automatic:
            raise ConfigError("<argument>", "spec", "a parallel build needs the problem's "
                              "definition for its workers: spec=ProblemSpec.from_file(file)")
        parallel = SERIAL  # automatic without a spec: the workers could not rebuild the problem
    label = f"{method} {robot.name}"
    try:
        if parallel.serial:
            _build_serial(m, ProgressBar(label, enabled=progress), saver, chunk)
        else:
            until = time.monotonic() + PROBE_SECONDS if parallel.automatic else None
            before = m.build_progress()[0]
            if until is not None:
                _build_serial(m, ProgressBar(label, enabled=progress), saver, chunk, until)
            if not m.complete and (until is None or _pays(m, before, PROBE_SECONDS)):
                runner(m, parallel, spec, f"{label} ({parallel.describe()})",
                       progress, saver)
            elif not m.complete:
                _build_serial(m, ProgressBar(label, enabled=progress), saver, chunk)
    except KeyboardInterrupt:
        if saver.path is not None:
            saver.save(m, complete=False)
            logger.info("build interrupted: partial map saved to %s (resume with resume=True)",
                        saver.path)
        raise
    prov = dict(prov, complete=True)
    if saver.path is not None:
        _save_checkpoint(m, saver.path, prov, complete=True)
    m.provenance = prov
    return m


class _Checkpoints:
    """Writes a partial map to ``path`` every ``every`` seconds, or less often for maps whose
    write takes long: at most a 1 / CHECKPOINT_COST share of the build goes into checkpoints
    (a 16.7M-cell grid's 150 MB take ~1 s to write)."""

    def __init__(self, path: Path | None, prov: dict, every: float) -> None:
        self.path, self.prov, self.every = path, prov, every
        self.last = time.monotonic()
        self.cost = 0.0

    def maybe_save(self, m: CertifiedMap) -> None:
        wait = max(self.every, CHECKPOINT_COST * self.cost) if self.every > 0 else 0.0
        if self.path is not None and time.monotonic() - self.last >= wait:
            self.save(m, complete=False)

    def save(self, m: CertifiedMap, complete: bool) -> None:
        if self.path is not None:
            t = time.monotonic()
            _save_checkpoint(m, self.path, self.prov, complete=complete)
            self.last = time.monotonic()
            self.cost = self.last - t


def _build_serial(m: CertifiedMap, bar: ProgressBar, saver: _Checkpoints, chunk: int | None,
                  until: float | None = None) -> None:
    """``build_step`` in chunks of ~STEP_SECONDS until the map is complete (or ``until``, a
    ``time.monotonic()`` value, has passed)."""
    step = int(chunk) if chunk else 256
    try:
        while True:
            t = time.monotonic()
            done = m.build_step(step)
            dt = time.monotonic() - t
            bar.update(*m.build_progress())
            if done or (until is not None and time.monotonic() >= until):
                break
            if not chunk:
                # Aim at STEP_SECONDS per call (results do not depend on the chunking).
                scale = STEP_SECONDS / dt if dt > 1e-4 else 4.0
                step = int(min(max(step * min(max(scale, 0.25), 4.0), 16), 1 << 16))
            saver.maybe_save(m)
    finally:
        bar.close(*m.build_progress())


def _pays(m: CertifiedMap, before: int, spent: float) -> bool:
    """True when the rest of the build, at the rate of its last ``spent`` seconds (which
    took it from ``before`` units of work done), would take longer than PARALLEL_AFTER seconds
    (then starting local workers pays)."""
    done, total = m.build_progress()
    rate = (done - before) / max(spent, 1e-9)
    return rate <= 0 or (total - done) / rate > PARALLEL_AFTER


def _build_blocks(m: UniformGrid, parallel: Parallel, spec: ProblemSpec, label: str,
                  progress: bool, saver: _Checkpoints) -> None:
    """Certify the grid's pending cells in blocks on a Dask cluster; checkpoint every few
    seconds (a checkpoint holds every finished block)."""
    from .parallel_build import build_grid_blocks, default_block

    bar = ProgressBar(label, unit="blocks", after=0.0, enabled=progress)
    t = time.perf_counter()
    first = m.build_progress()[0]
    m.build_step(CELL_PROBE)  # the cost of a cell sizes the blocks (these cells are kept)
    cell_seconds = (time.perf_counter() - t) / max(1, m.build_progress()[0] - first)
    pending = m.build_progress()[1] - m.build_progress()[0]
    if not pending:
        return
    with dask_client(parallel) as client:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        block = int(parallel.block or default_block(pending, workers, cell_seconds))
        logger.info("grid: %d cells in blocks of %d on %s (%.3g s a cell)", pending, block,
                    parallel.describe(), cell_seconds)
        progress = [0, 0]

        def on_block(done: int, total: int) -> None:
            progress[:] = [done, total]
            bar.update(done, total)
            saver.maybe_save(m)

        try:
            build_grid_blocks(m, client, spec, block, on_block)
        finally:
            bar.close(*progress)


def _build_rounds(m: SampleCovering, parallel: Parallel, spec: ProblemSpec, label: str,
                  progress: bool, saver: _Checkpoints) -> None:
    """Evaluate the covering's rounds on a Dask cluster, each split over the workers;
    checkpoint every few seconds between rounds."""
    from .parallel_build import build_covering_rounds

    bar = ProgressBar(label, unit="candidates", after=0.0, enabled=progress)

    def on_round() -> None:
        bar.update(*m.build_progress())
        saver.maybe_save(m)

    with dask_client(parallel) as client:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        try:
            build_covering_rounds(m, client, spec, workers, on_round)
        finally:
            bar.close(*m.build_progress())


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


__all__ = ["CHECKPOINT_EVERY", "PARALLEL_AFTER", "PROBE_SECONDS", "ProgressBar", "build_map"]
