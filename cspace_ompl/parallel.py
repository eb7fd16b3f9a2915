"""Where parallel work runs: a Dask cluster, local worker processes or an existing scheduler.

cspace_ompl schedules nothing itself: map builds (:mod:`cspace_ompl.maps.parallel_build`) and
benchmark sweeps (:mod:`cspace_ompl.bench`) cut their work into independent tasks and hand them
to ``dask.distributed``. :class:`Parallel` says where: ``workers`` local worker processes (a
``LocalCluster``, one thread each: the work is Python and holds the GIL), or the scheduler at
``scheduler`` (``tcp://host:8786``: any cluster started with ``dask scheduler`` / ``dask worker``,
dask-jobqueue or dask-kubernetes). A task carries the problem's definition
(:class:`cspace_ompl.problem_spec.ProblemSpec`), never a robot or a path; each worker rebuilds and
caches what it needs.

:func:`dask_client` opens the client (and the local cluster) and closes them in the order that
keeps Dask's shutdown quiet: the client first, then the cluster, with ``distributed``'s loggers
held at CRITICAL in this process (a worker that leaves mid-build is Dask's business: it reruns
the task elsewhere) and the local workers' logs silenced likewise. :func:`run_tasks` submits tasks and hands
their results back as they finish.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from .errors import ClusterError, CSpaceError, SchedulerUnreachable

__all__ = ["Parallel", "SERIAL", "completed", "dask_client", "machine_cores", "run_tasks", "submit",
           "worker_call"]

#: Seconds to wait for workers to join an existing scheduler that has none.
WORKER_WAIT = 60.0

#: Dask settings of the local workers. Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_`` for its
#: workers, which turns off glibc's adaptive mmap threshold: every numpy temporary of a
#: certification batch (~1 MB) is then mapped and unmapped afresh, and a worker certifies grid
#: cells ~2x slower than a plain process (measured: 2.0-2.5 vs 4.2-5.1 us a cell, planar arm).
#: Unset here; for ``dask worker`` see the README (Running on a cluster).
LOCAL_WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def machine_cores() -> int:
    """Cores this process may use (the CPU affinity mask, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Parallel:
    """Where a build or a sweep runs.

    Attributes:
        workers: Local worker processes; None: one per core (:func:`machine_cores`), and then a
            map build goes parallel only when it is long enough to pay for starting them
            (:func:`cspace_ompl.maps.build.build_map`); 1: the serial path, no Dask at all.
            Ignored with ``scheduler``.
        scheduler: Address of an existing Dask scheduler (``tcp://host:8786``), or None.
        block: Grid cells per task (None: chosen from the grid and the number of workers).
        timeout: Seconds to reach the scheduler before :class:`SchedulerUnreachable`.
    """

    workers: int | None = None
    scheduler: str | None = None
    block: int | None = None
    timeout: float = 10.0

    def __post_init__(self) -> None:
        if self.workers is not None and int(self.workers) < 1:
            raise ClusterError("local Dask cluster", f"workers must be at least 1, got {self.workers}")
        if self.block is not None and int(self.block) < 1:
            raise ClusterError("local Dask cluster", f"block must be at least 1 cell, got {self.block}")

    @property
    def serial(self) -> bool:
        """True when nothing runs on Dask (one local worker and no scheduler)."""
        return self.scheduler is None and self.local_workers == 1

    @property
    def automatic(self) -> bool:
        """True when the caller named neither a worker count nor a scheduler."""
        return self.scheduler is None and self.workers is None

    @property
    def local_workers(self) -> int:
        """The number of local worker processes (the machine's cores when not given)."""
        return int(self.workers) if self.workers is not None else machine_cores()

    def describe(self) -> str:
        """Where the work runs, for messages and result headers."""
        if self.scheduler is not None:
            return f"Dask scheduler {self.scheduler}"
        n = self.local_workers
        return "serial" if n == 1 else f"{n} local worker processes"


#: Run everything in this process.
SERIAL = Parallel(workers=1)


@contextlib.contextmanager
def _quiet_distributed() -> Iterator[None]:
    """``distributed``'s loggers at CRITICAL in this process while the client lives (a task's
    error reaches the caller as an exception; what Dask logs besides, heartbeats failing while
    a cluster shuts down or a worker dies, is not the user's business)."""
    import distributed  # noqa: F401  (creates its loggers, some with levels of their own)

    names = [n for n in list(logging.root.manager.loggerDict)
             if n.split(".")[0] in ("distributed", "tornado")]
    saved = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for n, level in saved.items():
            logging.getLogger(n).setLevel(level)


def _probe(address: str, timeout: float) -> None:
    """Fail at once when a ``tcp://`` address refuses connections (Dask's client would retry
    until its timeout); other addresses are left to the client."""
    parsed = urlsplit(address if "://" in address else f"tcp://{address}")
    if parsed.scheme != "tcp" or parsed.hostname is None:
        return
    try:
        port = parsed.port or 8786
        with socket.create_connection((parsed.hostname, port), timeout=timeout):
            pass
    except (OSError, ValueError) as exc:  # ValueError: a port that is not a number
        why = getattr(exc, "strerror", None) or exc
        raise SchedulerUnreachable(
            f"Dask scheduler {address}",
            f"cannot connect ({why}); start one with 'dask scheduler' and "
            "workers with 'dask worker ADDRESS'") from exc


def _connect(parallel: Parallel):
    from distributed import Client

    _probe(str(parallel.scheduler), parallel.timeout)
    try:
        return Client(parallel.scheduler, timeout=f"{parallel.timeout}s",
                      set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise SchedulerUnreachable(
            f"Dask scheduler {parallel.scheduler}",
            f"no scheduler answers within {parallel.timeout:g} s ({type(exc).__name__}); start "
            "one with 'dask scheduler' and workers with 'dask worker ADDRESS'") from exc


def _check_workers(client, where: str) -> None:
    """Every worker runs this cspace_ompl (a task built on another version could certify
    differently); an existing cluster without workers gets :data:`WORKER_WAIT` s to grow one."""
    from .versions import own_version

    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT)
    except (TimeoutError, OSError) as exc:
        raise ClusterError(where, f"no worker joined within {WORKER_WAIT:g} s; start one with "
                                  "'dask worker ADDRESS'") from exc
    ours = own_version()
    theirs = client.run(_worker_version)
    other = sorted({v for v in theirs.values() if v != ours})
    if other:
        raise ClusterError(where, f"workers run cspace_ompl {', '.join(other)}, this client "
                                    f"{ours}: install the same version on every worker")


def _worker_version() -> str:
    from .versions import own_version

    return own_version()


@contextlib.contextmanager
def _environ_kept() -> Iterator[None]:
    """This process's environment as it was (Dask's in-process nannies set the workers'
    variables, ``OMP_NUM_THREADS=1`` and the like, in it)."""
    saved = dict(os.environ)
    try:
        yield
    finally:
        for k in set(os.environ) - set(saved):
            del os.environ[k]
        os.environ.update(saved)


@contextlib.contextmanager
def dask_client(parallel: Parallel) -> Iterator[Any]:
    """A ``distributed.Client`` for ``parallel`` (module docstring), closed on exit.

    Raises:
        SchedulerUnreachable: No scheduler answers at ``parallel.scheduler``.
        ClusterError: No worker joins, or a worker runs another cspace_ompl version.
    """
    with _quiet_distributed():
        if parallel.scheduler is not None:
            client = _connect(parallel)
            try:
                _check_workers(client, f"Dask scheduler {parallel.scheduler}")
                yield client
            finally:
                client.close()
            return
        import dask
        from distributed import Client, LocalCluster

        with _environ_kept(), dask.config.set(LOCAL_WORKER_CONFIG), \
                LocalCluster(n_workers=parallel.local_workers, threads_per_worker=1,
                             processes=True, dashboard_address=":0",
                             silence_logs=logging.CRITICAL) as cluster:
            with Client(cluster, set_as_default=False) as client:
                yield client


def worker_call(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` on a worker, with cspace_ompl's errors made safe to send back.

    A :class:`CSpaceError` subclass whose constructor takes other arguments than its message
    cannot be rebuilt by pickle on the client; it travels as a :class:`ClusterError` carrying
    its message.
    """
    try:
        return fn(*args)
    except ClusterError:
        raise
    except CSpaceError as exc:
        raise ClusterError("Dask worker", f"{type(exc).__name__}: {exc}") from None


def submit(client, fn: Callable[..., Any], *args: Any):
    """A future of ``fn(*args)`` on the cluster (through :func:`worker_call`); ``args`` may hold
    other futures (Dask hands the task their results and reruns them if a worker loses them)."""
    return client.submit(worker_call, fn, *args, pure=False)


def completed(client, futures: Sequence[Any]) -> Generator[tuple[int, Any], None, None]:
    """``(index, result)`` of each future as it finishes. A task that raises stops the
    iteration with its error; on any exception (Ctrl-C included) the futures not yet finished
    are cancelled before it propagates."""
    from distributed import as_completed

    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for future, result in as_completed(futures, loop=client.loop, with_results=True):
            yield index[future.key], result
    except BaseException:
        client.cancel(list(futures))
        raise


def run_tasks(client, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
              on_result: Callable[[int, Any], None]) -> None:
    """Run ``fn(*calls[i])`` for every i on the cluster; ``on_result(i, result)`` is called in
    this process as each task finishes (in completion order); errors as :func:`completed`."""
    futures = [submit(client, fn, *args) for args in calls]
    with contextlib.closing(completed(client, futures)) as results:
        for i, result in results:
            on_result(i, result)
