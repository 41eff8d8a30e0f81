"""Running the per-case simulations and sensitivities of a calibration trial: in this process, on local
worker processes, or on a Dask cluster (a LocalCluster started here, or an existing scheduler), the
executors of the manifold sweeps (harness.manifold).

A worker that dies in the middle of a sweep costs time, not results: Dask reschedules its tasks on the
other workers (up to its `distributed.scheduler.allowed-failures`), and the process pool here is
rebuilt and the unfinished cases resubmitted. A case that fails for its own reason (the FMU refuses the
trial's parameters) is not an exception: the task returns a CaseResponse with `failure` set, which is
reported and rejects the trial; it is never retried.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable, Sequence

from harness.manifold import DaskExecutor, SerialExecutor

__all__ = ["DaskExecutor", "LocalDaskExecutor", "ResilientProcessExecutor", "SerialExecutor", "make_executor",
           "run_all"]


class ResilientProcessExecutor:
    """concurrent.futures worker processes; a pool broken by a dying worker is rebuilt and the tasks
    that had not returned are submitted again (at most `max_restarts` times per sweep)."""

    def __init__(self, max_workers: int | None = None, max_restarts: int = 3) -> None:
        self.max_workers = max_workers
        self.max_restarts = max_restarts
        self._pool: ProcessPoolExecutor | None = None
        self.restarts = 0

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterable[tuple[int, Any]]:
        items = list(items)
        pending = set(range(len(items)))
        restarts = 0
        while pending:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=self.max_workers)
            futures = {self._pool.submit(fn, items[i]): i for i in sorted(pending)}
            try:
                for fut in as_completed(futures):
                    i = futures[fut]
                    result = fut.result()
                    pending.discard(i)
                    yield i, result
            except BrokenProcessPool:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                restarts += 1
                self.restarts += 1
                if restarts > self.max_restarts:
                    raise RuntimeError(f"worker processes died {restarts} times in one sweep; {len(pending)} "
                                       f"case(s) unfinished") from None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class LocalDaskExecutor(DaskExecutor):
    """A Dask LocalCluster of worker processes started (and stopped) by this executor."""

    def __init__(self, n_workers: int = 2, threads_per_worker: int = 1) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - an optional extra
            raise RuntimeError("--dask needs dask[distributed] (pip install -e '.[dask]')") from exc
        self.cluster = LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker, processes=True,
                                    dashboard_address=None)
        super().__init__(client=Client(self.cluster))

    def close(self) -> None:
        self.client.close()
        self.cluster.close()


def make_executor(dask: str | None = None, workers: int | None = None):
    """`dask`: 'local' (a LocalCluster), a scheduler address tcp://HOST:PORT, or None;
    without Dask: worker processes, or this process for workers == 1."""
    if dask == "local":
        return LocalDaskExecutor(n_workers=workers or 2)
    if dask:
        return DaskExecutor(address=dask)
    if workers == 1:
        return SerialExecutor()
    return ResilientProcessExecutor(workers)


def run_all(executor, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    """fn over items through the executor, results in the order of items."""
    items = list(items)
    out: list[Any] = [None] * len(items)
    for i, r in executor.imap(fn, items):
        out[i] = r
    return out
