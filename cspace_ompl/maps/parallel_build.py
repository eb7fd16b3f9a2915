"""Parallel map builds on Dask: a grid's cells in blocks, a covering's rounds in chunks.

Grids. Every cell's label and margin depend on the cell alone (:meth:`UniformGrid.certify_cells`),
so the cells still to certify (:meth:`UniformGrid.pending_ranges`) are cut into blocks of
consecutive flat indices, each block is one task, and each result is stored by
:meth:`UniformGrid.apply_cells` as it arrives, in whatever order: the merged grid equals the serial
build bit for bit. A task carries the problem's definition (:class:`ProblemSpec`) and a
:class:`CellTask`; a worker rebuilds the problem and its certifier once (cached per process by
the spec's digest, the bound and the backend) and checks the robot and scene hashes against the
client's before it certifies anything.

Block size (:func:`default_block`). A task costs a fixed overhead (scheduling and messages:
2-30 ms on a busy 2-core machine, ``scripts/bench_parallel.py``) plus its cells, whose cost
ranges from ~3 us (planar arms) to ~150 us (the Panda). Blocks are sized by time, from the cost
of the build's first cells: about :data:`BLOCKS_PER_WORKER` blocks per worker balance the load
(the last blocks finish while others still run) and give a checkpoint or a retried task little
work to redo, but no block takes less than :data:`MIN_TASK_SECONDS` (the overhead stays a few
percent) nor more than :data:`MAX_TASK_SECONDS`.

Coverings. A round of candidates (256) depends on the balls of the rounds before it (which
candidates it skips), so rounds stay in order; a round's candidates are cut into one chunk per
worker, each chunk one task (:func:`evaluate_samples`: a ball per candidate, one query each),
and the chunks are stored in order (:meth:`SampleCovering.add_candidates`): the serial covering
again. A Panda round costs ~0.2-1 s (distances, witness depths), far above a task's overhead; a
planar arm's ~2 ms is below it, and :func:`cspace_ompl.maps.build.build_map` keeps such builds
serial unless told otherwise.

Trees are built serially: a refinement round (16 boxes, 32 queries: ~1 ms on a planar arm,
~80 ms on the Panda) is chosen from the results of the round before; on the Panda a round split
in two tasks could pay on idle cores, not implemented (batching rounds would change which boxes
are split).

Warm starts. coal's GJK/EPA start from each pair's previous query, which moves answers by an ulp
(:mod:`cspace_ompl.distance.coal_`). A task therefore first queries the configuration the serial
build queried just before its first one (and discards the answer), or starts from a new
certifier where the serial build had one: cell 0, a covering's first sample.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..parallel import run_tasks
from ..problem_spec import ProblemSpec
from .cells import Certifier, make_certifier
from .covering import SampleCovering
from .grid import UniformGrid

__all__ = ["BLOCKS_PER_WORKER", "CellTask", "MIN_BLOCK", "block_ranges",
           "build_covering_rounds", "build_grid_blocks", "certify_block", "default_block",
           "evaluate_samples"]

#: Fewest candidates a covering task gets.
MIN_CHUNK = 16

#: Smallest grid block [cells] a task gets (the last block of a range may be smaller).
MIN_BLOCK = 256

#: Largest grid block [cells]: keeps a task's result (9 bytes a cell) to ~10 MB.
MAX_BLOCK = 1 << 20

#: Blocks per worker a build aims at.
BLOCKS_PER_WORKER = 8

#: Shortest and longest a block should take [s].
MIN_TASK_SECONDS, MAX_TASK_SECONDS = 0.1, 2.0

_CERTIFIERS: dict[tuple[str, str, str], Certifier] = {}
_LOCK = threading.Lock()


@dataclass(frozen=True)
class Certification:
    """What a worker needs, besides the problem, to certify anything for a map.

    Attributes:
        robot_hash, scene_hash: The client's ``content_hash()`` values; a worker whose rebuilt
            problem hashes otherwise refuses the task.
        bound: Displacement bound kind.
        backend: Distance backend name.
    """

    robot_hash: str
    scene_hash: str
    bound: str
    backend: str

    @classmethod
    def of(cls, cert: Certifier) -> Certification:
        return cls(cert.robot.content_hash(), cert.distance.scene.content_hash(),
                   cert.bound.kind, cert.distance.name)

    def certifier(self, spec: ProblemSpec, fresh: bool = False) -> Certifier:
        """This process's certifier (cached), or a new one (``fresh``: no query history)."""
        if not fresh:
            return worker_certifier(spec, self.robot_hash, self.scene_hash, self.bound,
                                    self.backend)
        problem = spec.load(self.robot_hash, self.scene_hash)
        return make_certifier(problem.robot, problem.scene, self.bound, self.backend)


@dataclass(frozen=True)
class CellTask:
    """What a worker needs, besides the problem, to certify cells of one grid.

    Attributes:
        certification: The robot and scene hashes, the bound and the backend.
        resolution: Cells per joint.
        inflation: The grid's relative cell inflation (:data:`cspace_ompl.maps.grid.INFLATION`).
    """

    certification: Certification
    resolution: tuple[int, ...]
    inflation: float

    @classmethod
    def of(cls, grid: UniformGrid) -> CellTask:
        return cls(Certification.of(grid.certifier), tuple(int(v) for v in grid.resolution),
                   float(grid.inflation))


def worker_certifier(spec: ProblemSpec, robot_hash: str, scene_hash: str, bound: str,
                     backend: str) -> Certifier:
    """The certifier of the spec's problem in this process (built once, then cached)."""
    key = (spec.digest, bound, backend)
    with _LOCK:
        cert = _CERTIFIERS.get(key)
        if cert is None:
            problem = spec.load(robot_hash, scene_hash)
            cert = make_certifier(problem.robot, problem.scene, bound, backend)
            _CERTIFIERS[key] = cert
    spec.load(robot_hash, scene_hash)  # cached: checks the hashes of every task
    return cert


def certify_block(spec: ProblemSpec, task: CellTask, start: int,
                  stop: int) -> tuple[int, int, np.ndarray, np.ndarray]:
    """A worker's task: labels (uint8) and margins [m] of grid cells ``start .. stop - 1``.

    The block starting at cell 0 gets a new certifier, as the serial build's first cell does
    (:meth:`UniformGrid.certify_cells`: coal's warm starts)."""
    cert = task.certification.certifier(spec, fresh=start == 0)
    grid = UniformGrid.certifying(cert, task.resolution, task.inflation)
    labels, margins = grid.certify_cells(start, stop)
    return start, stop, labels, margins


def default_block(cells: int, workers: int, cell_seconds: float) -> int:
    """Cells per block for ``cells`` pending cells on ``workers`` workers, each cell costing
    about ``cell_seconds`` (module docstring)."""
    want: float = math.ceil(cells / max(1, workers * BLOCKS_PER_WORKER))
    per = max(cell_seconds, 1e-9)
    want = min(max(want, MIN_TASK_SECONDS / per), MAX_TASK_SECONDS / per)
    return int(min(max(want, MIN_BLOCK), MAX_BLOCK))


def block_ranges(pending: list[tuple[int, int]], block: int) -> list[tuple[int, int]]:
    """The pending ranges cut into blocks of at most ``block`` cells, in order."""
    out: list[tuple[int, int]] = []
    for a, b in pending:
        out.extend((s, min(b, s + block)) for s in range(a, b, block))
    return out


def build_grid_blocks(grid: UniformGrid, client, spec: ProblemSpec, block: int,
                      on_block: Callable[[int, int], None]) -> None:
    """Certify every pending cell of ``grid`` on the cluster, block by block.

    Args:
        grid: The grid being built (its certifier is the client's).
        client: A ``distributed.Client``.
        spec: The definition of the grid's problem.
        block: Cells per task.
        on_block: Called after each block is stored, with (blocks done, blocks in total).
    """
    ranges = block_ranges(grid.pending_ranges(), block)
    task = CellTask.of(grid)
    done = 0

    def store(_i: int, result: tuple[int, int, np.ndarray, np.ndarray]) -> None:
        nonlocal done
        grid.apply_cells(*result)
        done += 1
        on_block(done, len(ranges))

    run_tasks(client, certify_block, [(spec, task, a, b) for a, b in ranges], store)


# ====================================================================== coverings
def evaluate_samples(spec: ProblemSpec, task: Certification, X: np.ndarray,
                     before: np.ndarray | None) -> tuple[np.ndarray, ...]:
    """A worker's task: the balls at candidates X (m, n), as :meth:`SampleCovering.evaluate`
    returns them.

    ``before`` is the configuration the serial build queried just before X[0] (queried first,
    its answer discarded: coal's warm starts), None where the serial build had a new certifier.
    """
    cert = task.certifier(spec, fresh=before is None)
    if before is not None:
        cert.distance.pair_distances_batch(np.asarray(before, dtype=np.float64)[None, :])
    return SampleCovering(cert, samples=0).evaluate(X)


def build_covering_rounds(cov: SampleCovering, client, spec: ProblemSpec, workers: int,
                          on_round: Callable[[], None]) -> None:
    """Evaluate the covering's remaining rounds on the cluster, each round's candidates in one
    chunk per worker (module docstring); ``on_round`` is called after each round is stored."""
    task = Certification.of(cov.certifier)
    while True:
        todo = cov.round_candidates()
        if todo.size == 0:
            return
        chunks = np.array_split(todo, max(1, min(workers, todo.size // MIN_CHUNK)))
        calls, at = [], 0
        for chunk in chunks:
            before = cov.candidate_points(todo[at - 1:at])[0] if at else cov.last_centre()
            calls.append((spec, task, cov.candidate_points(chunk), before))
            at += chunk.size
        results: list = [None] * len(calls)
        run_tasks(client, evaluate_samples, calls, results.__setitem__)
        for chunk, result in zip(chunks, results):
            cov.add_candidates(chunk, *result)
        on_round()
