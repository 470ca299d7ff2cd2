"""Where a regime map's tasks run (:mod:`.regime_map`): in this process, in a local process pool,
or on a Dask distributed cluster.

Each executor has ``slots`` (tasks that can run at once), ``submit(spec, indices)`` (a handle of
one task, :func:`.regime_map.compute_batch`), ``wait_first(handles)`` (``[(handle, result)]`` of
the tasks that have finished, waiting for at least one), ``cancel(handles)`` and ``close()``.

* :class:`InProcess`: one slot, the tasks run here (``--workers 1``; no process is started).
* :class:`LocalPool`: ``concurrent.futures.ProcessPoolExecutor`` with one process per core by
  default (spawned, so a pool never inherits numba's threads); each process runs numba on
  cores/processes threads, one by default.  Needs no Dask.
* :class:`DaskCluster`: an existing Dask distributed cluster, ``distributed.Client(address)``
  (a user starts ``dask scheduler`` and ``dask worker`` processes, docs/SCALING.md).  Dask is
  imported here only, when this executor is made.  Slots are the workers' threads; a worker
  runs its tasks with numba's threads chosen by timing (``threads="auto"``).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures

from rotor_sim.jit import JIT_ENABLED
from rotor_sim.model.params import ParameterError

from rotor_monitor.sweeps.regime_map import compute_batch


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


class _Job:
    def __init__(self, spec, indices):
        self.spec, self.indices = spec, list(indices)


class InProcess:
    """The tasks in this process, one after the other (each computed when it is waited for)."""

    slots = 1
    name = "this process"

    def submit(self, spec, indices) -> _Job:
        return _Job(spec, indices)

    def wait_first(self, handles):
        job = handles[0]
        return [(job, compute_batch(job.spec, job.indices))]

    def cancel(self, handles) -> None:
        pass

    def close(self, wait: bool = True) -> None:
        pass


def _init_local(threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops the pool
    if JIT_ENABLED:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


class LocalPool:
    """A pool of ``workers`` spawned processes (default one per core)."""

    def __init__(self, workers: int | None = None):
        cores = os.cpu_count() or 1
        self.slots = int(workers or cores)
        if self.slots < 1:
            raise ParameterError(f"--workers: expected at least 1, got {workers}")
        self.threads = max(1, cores // self.slots)
        self.name = f"{self.slots} local processes"
        self.pool = None

    def submit(self, spec, indices):
        if self.pool is None:  # kept for the whole map: its processes have compiled the kernels
            self.pool = ProcessPoolExecutor(
                max_workers=self.slots,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_local,
                initargs=(self.threads,),
            )
        return self.pool.submit(compute_batch, spec, list(indices), "auto")

    def wait_first(self, handles):
        done, _ = wait_futures(handles, return_when=FIRST_COMPLETED)
        return [(f, f.result()) for f in done]

    def cancel(self, handles) -> None:
        for f in handles:
            f.cancel()

    def close(self, wait: bool = True) -> None:
        if self.pool is None:
            return
        if not wait:  # interrupted: do not let the running batches finish
            procs = getattr(self.pool, "_processes", None) or {}
            for proc in list(procs.values()):
                proc.terminate()
        self.pool.shutdown(wait=wait, cancel_futures=True)
        self.pool = None


class DaskCluster:
    """The Dask distributed cluster whose scheduler is at ``address`` (e.g. ``tcp://HOST:8786``);
    with ``workers``, wait (up to ``timeout`` s) until that many workers have joined."""

    def __init__(self, address: str, workers: int | None = None, timeout: float = 10.0):
        flag = f"--scheduler {address}"
        try:
            from distributed import Client
        except ImportError:
            raise ParameterError(f"{flag}: needs Dask distributed (pip install -r requirements.txt)") from None
        try:
            self.client = Client(address, timeout=f"{timeout}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"{flag}: cannot reach the Dask scheduler ({_first_line(exc)})") from None
        want = int(workers or 1)
        try:
            self.client.wait_for_workers(want, timeout=timeout)
        except (TimeoutError, OSError):
            have = len(self.client.scheduler_info().get("workers", {}))
            self.client.close()
            raise ParameterError(
                f"{flag}: {have} worker(s) joined within {timeout:g} s, expected at least {want} "
                f"(start them with: dask worker {address})"
            ) from None
        info = self.client.scheduler_info()["workers"]
        self.slots = max(1, sum(int(w.get("nthreads", 1)) for w in info.values()))
        self.name = f"Dask at {address}, {len(info)} worker(s), {self.slots} thread(s)"
        from distributed import as_completed

        self.finished = as_completed([], loop=self.client.loop)  # the submitted tasks, as they finish

    def submit(self, spec, indices):
        f = self.client.submit(compute_batch, spec, list(indices), "auto", pure=False)
        self.finished.add(f)
        return f

    def wait_first(self, handles):
        f = next(self.finished)
        return [(f, f.result())]

    def cancel(self, handles) -> None:
        self.client.cancel(list(handles))

    def close(self, wait: bool = True) -> None:
        if self.client.status not in ("closing", "closed"):
            self.client.close()


def executor(scheduler: str = "local", workers: int | None = None, timeout: float = 10.0):
    """The executor of a ``--scheduler`` value: ``local`` (a pool; this process with one worker)
    or a Dask scheduler address ``tcp://HOST:PORT``."""
    if workers is not None and workers < 1:
        raise ParameterError(f"--workers: expected at least 1, got {workers}")
    if scheduler == "local":
        return InProcess() if workers == 1 else LocalPool(workers)
    if "://" not in scheduler:
        raise ParameterError(
            f"--scheduler: expected local or a Dask scheduler address tcp://HOST:PORT, got {scheduler!r}"
        )
    return DaskCluster(scheduler, workers, timeout)
