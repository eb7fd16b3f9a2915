"""Parallel grid builds on Dask equal the serial build bit for bit.

* a 2-worker ``LocalCluster``: grids with the planar, coal and fcl backends in blocks much smaller
  than the serial batches (so the cells are certified in other company than serially); coverings
  (the Panda's too: witness depths, coal warm starts) round by round;
* ``dask scheduler`` and ``dask worker`` started as processes on 127.0.0.1: the CLI builds through
  ``--scheduler`` while the worker process is killed after the first block (its nanny starts a
  new one, Dask reruns the lost tasks) and the map is still the serial one;
* an interrupted parallel build resumes (in parallel, or serially) to the same map;
* an unreachable scheduler is one ``error:`` line and exit code 2.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.cli import main
from cspace_ompl.errors import SchedulerUnreachable
from cspace_ompl.maps.build import CELL_PROBE, build_map
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.io import load_map, read_arrays
from cspace_ompl.parallel import Parallel, dask_client
from cspace_ompl.problem import load_problem
from cspace_ompl.problem_spec import ProblemSpec

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "configs/problems/three_link.yaml"
PANDA = ROOT / "configs/problems/panda_table_shelf.yaml"
DASK = Path(sys.executable).with_name("dask")


def _arrays(m) -> dict[str, np.ndarray]:
    return m.to_arrays()


def _assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    a = {k: v for k, v in a.items() if k not in ("provenance", "format_version")}
    b = {k: v for k, v in b.items() if k not in ("provenance", "format_version")}
    assert sorted(a) == sorted(b)
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert (x.dtype, x.shape, x.tobytes()) == (y.dtype, y.shape, y.tobytes()), k


def _serial(path: Path, resolution: int, backend: str | None = None, **kw):
    p = load_problem(path)
    return build_map(p.robot, p.scene, method="grid", resolution=resolution,
                     backend=backend or p.backend, progress=False, **kw)


def _parallel(path: Path, resolution: int, parallel: Parallel, backend: str | None = None, **kw):
    p = load_problem(path)
    return build_map(p.robot, p.scene, method="grid", resolution=resolution,
                     backend=backend or p.backend, progress=False, parallel=parallel,
                     spec=ProblemSpec.from_file(path), **kw)


@pytest.fixture(scope="module")
def local_cluster():
    """A 2-worker LocalCluster shared by this module's tests (its address)."""
    import dask
    from distributed import LocalCluster

    from cspace_ompl.parallel import LOCAL_WORKER_CONFIG

    with dask.config.set(LOCAL_WORKER_CONFIG), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                         dashboard_address=":0", silence_logs=50) as cluster:
        yield cluster.scheduler_address


@pytest.mark.parametrize("path, resolution, backend, block", [
    (THREE, 24, None, 1000),       # planar backend, 14 blocks
    (THREE, 12, "coal", 100),
    (THREE, 6, "fcl", 50),
])
def test_local_cluster_build_equals_serial(local_cluster, path, resolution, backend, block):
    serial = _serial(path, resolution, backend)
    par = _parallel(path, resolution, Parallel(scheduler=local_cluster, block=block), backend)
    _assert_same(_arrays(serial), _arrays(par))
    assert par.provenance["params"] == serial.provenance["params"]


@pytest.mark.parametrize("path, method, backend, kw", [
    (THREE, "covering", None, {"samples": 700}),            # 3 rounds of 256, then 188
    (THREE, "covering", "coal", {"samples": 600, "budget": 400}),  # the budget ends a round
    (PANDA, "covering", None, {"samples": 300}),            # 7 joints, meshes, witness depths
    (THREE, "tree", None, {"budget": 600}),                 # built serially when asked
])
def test_coverings_and_trees_asked_to_go_parallel_equal_serial(local_cluster, path, method,
                                                                backend, kw):
    p = load_problem(path)
    backend = backend or p.backend
    a = build_map(p.robot, p.scene, method=method, backend=backend, progress=False, **kw)
    b = build_map(p.robot, p.scene, method=method, backend=backend, progress=False,
                  parallel=Parallel(scheduler=local_cluster), spec=ProblemSpec.from_file(path),
                  **kw)
    _assert_same(_arrays(a), _arrays(b))


def test_interrupted_parallel_build_resumes_to_the_same_map(local_cluster, tmp_path,
                                                           monkeypatch):
    serial = _serial(THREE, 20)
    partial = tmp_path / "m.partial"
    applied = []
    real_apply = UniformGrid.apply_cells

    def interrupt_after_three(self, *args):
        if len(applied) == 3:
            raise KeyboardInterrupt
        applied.append(args[:2])
        real_apply(self, *args)

    par = Parallel(scheduler=local_cluster, block=500)
    monkeypatch.setattr(UniformGrid, "apply_cells", interrupt_after_three)
    with pytest.raises(KeyboardInterrupt):
        _parallel(THREE, 20, par, checkpoint=partial)
    monkeypatch.undo()
    p = load_problem(THREE)
    saved = load_map(partial, robot=p.robot, scene=p.scene)
    # CELL_PROBE cells certified here (to size the blocks), then 3 blocks of 500.
    assert saved.build_progress() == (CELL_PROBE + 1500, 8000)
    assert not saved.provenance["complete"]
    assert sum(b - a for a, b in saved.pending_ranges()) == 8000 - CELL_PROBE - 1500
    assert sorted(applied) == sorted(set(applied))
    # Resumed in parallel, and (from the same checkpoint) serially: both give the serial map.
    copy = tmp_path / "copy.partial"
    copy.write_bytes(partial.read_bytes())
    resumed = _parallel(THREE, 20, par, checkpoint=partial, resume=True)
    _assert_same(_arrays(serial), _arrays(resumed))
    resumed_serially = _serial(THREE, 20, checkpoint=copy, resume=True)
    _assert_same(_arrays(serial), _arrays(resumed_serially))


def test_out_of_order_blocks_then_serial_steps_give_the_serial_grid():
    p = load_problem(THREE)
    serial = _serial(THREE, 10)
    from cspace_ompl.maps.cells import make_certifier

    g = UniformGrid.start(make_certifier(p.robot, p.scene, "link", p.backend), 10)
    for a, b in ((700, 800), (100, 300), (950, 1000)):
        g.apply_cells(a, b, *g.certify_cells(a, b))
    assert g.pending_ranges() == [(0, 100), (300, 700), (800, 950)]
    assert g.build_progress() == (350, 1000)
    with pytest.raises(ValueError):
        g.apply_cells(250, 350, *g.certify_cells(250, 350))  # overlaps a finished range
    while not g.build_step(64):
        pass
    _assert_same(_arrays(serial), _arrays(g))


# ------------------------------------------------------------------ scheduler + worker processes
@pytest.fixture
def dask_processes(tmp_path):
    """``dask scheduler`` and one ``dask worker`` (one thread, behind a nanny) on 127.0.0.1;
    both process groups are killed at the end."""
    sched_file = tmp_path / "scheduler.json"
    procs = []

    # The README's worker setting (Running on a cluster): glibc's adaptive allocator kept.
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    env["DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON__MALLOC_TRIM_THRESHOLD_"] = "None"

    def start(*args: str) -> subprocess.Popen:
        p = subprocess.Popen([str(DASK), *args], stdout=subprocess.DEVNULL, env=env,
                             stderr=subprocess.DEVNULL, start_new_session=True, cwd=tmp_path)
        procs.append(p)
        return p

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(sched_file))
        deadline = time.monotonic() + 60
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        start("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
              "--host", "127.0.0.1", "--death-timeout", "60")
        yield address
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=30)


def test_cli_builds_through_a_scheduler_and_survives_a_killed_worker(
        dask_processes, tmp_path, monkeypatch, capsys):
    from distributed import Client

    with Client(dask_processes, timeout="30s") as watcher:
        watcher.wait_for_workers(1, timeout=60)
        (pid,) = watcher.run(os.getpid).values()
        assert list(watcher.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_").values()) == [None]
        killed = []
        real_apply = UniformGrid.apply_cells

        def kill_worker_after_first_block(self, *args):
            real_apply(self, *args)
            if not killed:
                os.kill(pid, signal.SIGKILL)
                killed.append(self.build_progress())

        monkeypatch.setattr(UniformGrid, "apply_cells", kill_worker_after_first_block)
        out = tmp_path / "m.npz"
        code = main(["build", str(THREE), "--method", "grid", "--resolution", "12",
                     "--backend", "fcl", "--block", "64", "--scheduler", dask_processes,
                     "--out", str(out)])
        monkeypatch.undo()
        _, err = capsys.readouterr()
        assert code == 0
        (after_kill,) = killed
        assert after_kill[0] < after_kill[1]  # the worker died with most of the build to do
        (new_pid,) = watcher.run(os.getpid).values()
        assert new_pid != pid  # the nanny started a new worker, which finished the build
    assert "Traceback" not in err and "CommClosedError" not in err
    serial = _serial(THREE, 12, "fcl")
    _assert_same(_arrays(serial), read_arrays(out))
    assert json.loads(str(read_arrays(out)["provenance"]))["complete"] is True


def test_unreachable_scheduler_is_one_error_line(tmp_path, capsys):
    code = main(["build", str(THREE), "--method", "grid", "--resolution", "8",
                 "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "m.npz")])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: Dask scheduler ")
    with pytest.raises(SchedulerUnreachable):
        with dask_client(Parallel(scheduler="tcp://127.0.0.1:1")):
            pass


def test_bad_worker_count_is_one_error_line(tmp_path, capsys):
    code = main(["build", str(THREE), "--resolution", "8", "--workers", "0",
                 "--out", str(tmp_path / "m.npz")])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "--workers" in err and ">= 1" in err


# ------------------------------------------------------------------ benchmark sweeps
SEED = ROOT / "configs/problems/seed_2r.yaml"
MBM_DIR = Path("/work/shared/mbm/panda/table_pick_panda")

#: Columns that depend on timing (how long runs took, how far a failing run got).
_TIMED = {"median_time", "median_time_found", "map_time", "plan_queries_median",
          "plan_queries_total", "total_queries", "time", "wall_time", "validity_checks",
          "motion_checks", "distance_queries", "verify_queries", "length", "waypoints",
          "verify_reason"}


def _untimed(rows):
    return [{k: v for k, v in r.items() if k not in _TIMED} for r in rows]


def test_completeness_sweep_on_workers_writes_what_serial_writes(local_cluster, tmp_path,
                                                                 capsys):
    from cspace_ompl import bench

    outs = {}
    for name, extra in (("serial", []), ("dask", ["--scheduler", local_cluster])):
        csv, log = tmp_path / f"{name}.csv", tmp_path / f"{name}.log"
        code = main(["bench", "completeness", str(SEED), "--resolutions", "8,16",
                     "--approx", "inner,outer,exact", "--trials", "2", "--time", "0.2",
                     "--out", str(csv), "--ompl-log", str(log), *extra])
        assert code == 0
        outs[name] = (bench.read_results_csv(csv), log.read_text(), capsys.readouterr().out)
    (meta_s, rows_s), log_s, out_s = outs["serial"]
    (meta_d, rows_d), log_d, out_d = outs["dask"]
    assert _untimed(rows_s) == _untimed(rows_d)
    assert meta_s["parallel"] == "serial" and meta_d["parallel"].startswith("Dask scheduler")
    assert "shared" in meta_d["timing"]
    # The same progress lines in the same order, and the OMPL log's planners and run counts.
    lines = [[ln.split(" found")[0] for ln in o.splitlines() if ln.startswith("  RRTConnect")]
             for o in (out_s, out_d)]
    assert lines[0] == lines[1] and len(lines[0]) == len(rows_s)
    count = [[ln for ln in t.splitlines() if ln.endswith(" runs")] for t in (log_s, log_d)]
    assert count[0] == count[1] and count[0]


@pytest.mark.skipif(not MBM_DIR.is_dir(), reason="MotionBenchMaker problems not available")
def test_mbm_sweep_on_workers_returns_the_serial_rows_in_order(local_cluster, tmp_path):
    import shutil

    from cspace_ompl import bench

    for k in ("0006", "0002"):  # 0006: goal in self-collision (skipped); 0002 planned
        for kind in ("request", "scene"):
            shutil.copy(MBM_DIR / f"{kind}{k}.yaml", tmp_path / f"{kind}{k}.yaml")
    runs_s, runs_d = [], []
    serial = bench.mbm_sweep(tmp_path, approxes=("inner",), time=1.0, runs=runs_s)
    dask = bench.mbm_sweep(tmp_path, approxes=("inner",), time=1.0, runs=runs_d,
                           parallel=Parallel(scheduler=local_cluster))
    assert [(r["request"], r["mode"]) for r in dask] == [
        (f"request{k}.yaml", m) for k in ("0002", "0006") for m in ("inner", "baseline")]
    # What does not depend on how long runs take (a 1 s planning limit on a loaded machine).
    keep = ("request", "mode", "skipped", "start_valid", "goal_valid")
    assert [{k: r.get(k) for k in keep} for r in serial] == \
        [{k: r.get(k) for k in keep} for r in dask]
    assert [r["note"] for r in serial if r["skipped"]] == [r["note"] for r in dask if r["skipped"]]
    assert [(r.key, r.problem) for r in runs_s] == [(r.key, r.problem) for r in runs_d]
    assert [r.status for r in runs_s[2:]] == [r.status for r in runs_d[2:]]  # request0006


def test_automatic_mode_keeps_a_short_build_serial(monkeypatch):
    """``Parallel()`` (the CLI's default) starts no cluster for a build that the serial probe
    finishes, and needs no spec to stay serial; named workers without a spec are refused."""
    from cspace_ompl.errors import ConfigError
    from cspace_ompl.maps import build as build_mod

    def no_cluster(parallel):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(build_mod, "dask_client", no_cluster)
    p = load_problem(THREE)
    kw = dict(method="grid", resolution=10, backend=p.backend, progress=False)
    serial = build_map(p.robot, p.scene, **kw)
    for spec in (ProblemSpec.from_file(THREE), None):
        _assert_same(_arrays(serial), _arrays(build_map(p.robot, p.scene, parallel=Parallel(),
                                                        spec=spec, **kw)))
    with pytest.raises(ConfigError, match="spec"):
        build_map(p.robot, p.scene, parallel=Parallel(workers=2), **kw)


def test_bounds_do_not_depend_on_the_batch_a_configuration_comes_in():
    """Parallel builds equal serial ones only if a cell's or sample's numbers do not depend on
    which other configurations share its batch: the pair bounds (link and joint) and the local
    radii's axis distances of 257 Panda configurations, evaluated at once and in batches of 1,
    3 and 64, are the same bits (a BLAS product rounds a single row differently)."""
    from cspace_ompl.bounds import DisplacementBound
    from cspace_ompl.distance import ExactDistance

    p = load_problem(ROOT / "configs" / "problems" / "panda_table_shelf.yaml")
    pairs = ExactDistance(p.robot, p.scene, "coal").pairs
    rng = np.random.default_rng(5)
    dq = rng.uniform(0.0, 0.3, size=(257, p.robot.n))
    C = rng.uniform(p.robot.lower, p.robot.upper, size=(257, p.robot.n))
    for kind in ("link", "joint"):
        b = DisplacementBound.build(p.robot, pairs, kind, local=kind == "link")
        full = b.pair_bounds(dq)
        A = b.local.axis_distances(C) if b.local is not None else None
        for m in (1, 3, 64):
            parts = range(0, 257, m)
            assert np.array_equal(full, np.concatenate([b.pair_bounds(dq[i:i + m]) for i in parts]))
            if A is not None:
                assert np.array_equal(A, np.concatenate([b.local.axis_distances(C[i:i + m])
                                                         for i in parts]))
