"""Executors for sweeps: a local process pool, or Dask distributed through the same
`concurrent.futures` interface (`Client.get_executor`), so the runner has one code path.

Workers run with BLAS/OpenMP pinned to one thread: a wall-clock planning budget suffers when
several workers' linear algebra threads compete for the same cores. The variables are set
in the environment the workers are started with (they must be set before numpy is imported,
which unpickling the task does), and restored in the parent afterwards.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

from eospp.experiments.request import BACKENDS

BLAS_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class ExecutorError(Exception):
    """The executor asked for cannot be provided (missing extra, unreachable scheduler)."""


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS reports one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Set the BLAS thread variables to 1 for processes started inside the block."""
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


PR_SET_PDEATHSIG = 1  # prctl(2) option: the signal a process gets when its parent dies


def _die_with_parent(parent: int) -> None:
    """Have the kernel kill this process when its parent dies (Linux; elsewhere nothing).

    Without it a worker of a SIGKILLed sweep runs on, re-parented to init, holding the
    parent's stdout and stderr open (a caller waiting on that pipe waits for it). The
    parent may already be gone by the time this runs: then exit now."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:
        os._exit(1)


def _init_worker(parent: int | None = None) -> None:
    """Pool worker start-up: Ctrl-C is the parent's to handle (it cancels and stops the
    workers), the worker dies with its parent (`parent`: its pid), and anything the worker
    starts inherits one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        _die_with_parent(parent)
    os.environ.update(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's worker processes now, rather than wait for the runs in flight."""
    kill = getattr(pool, "kill_workers", None)  # Python >= 3.14
    if kill is not None:
        kill()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.kill()


@contextmanager
def local_executor(workers: int | None = None) -> Iterator[Executor]:
    """A `ProcessPoolExecutor` of `workers` (default: the available cores) spawned processes.

    Spawned rather than forked, so each worker imports numpy afresh with one BLAS thread and
    inherits no locks or threads from the parent. Leaving the block by an exception (Ctrl-C,
    SIGTERM) cancels the queued runs and kills the running ones; a parent killed outright
    (SIGKILL) takes its workers with it (`_die_with_parent`).
    """
    workers = workers or available_cores()
    with single_threaded_blas():
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                   initargs=(os.getpid(),),
                                   mp_context=multiprocessing.get_context("spawn"))
        try:
            yield pool
        except BaseException:
            _stop_workers(pool)  # before shutdown, which forgets the processes
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def dask_executor(scheduler: str | None = None, workers: int | None = None
                  ) -> Iterator[Executor]:
    """A Dask `ClientExecutor`: connected to `scheduler` (e.g. "tcp://host:8786"), or to a
    `LocalCluster` of `workers` single-threaded worker processes started for the block."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ExecutorError("the dask backend needs the optional extra: "
                            "pip install 'eospp[dask]'") from None
    import logging

    cluster: Any = None
    with single_threaded_blas():
        try:
            if scheduler is not None:
                client = Client(scheduler, timeout="20s")
            else:
                cluster = LocalCluster(n_workers=workers or available_cores(),
                                       threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR,
                                       env=dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))
                client = Client(cluster)
        except (OSError, TimeoutError, ValueError) as exc:
            if cluster is not None:
                cluster.close()
            where = scheduler or "a local cluster"
            raise ExecutorError(f"cannot connect to {where}: {exc}") from None
        executor = client.get_executor(pure=False)
        try:
            yield executor
        except BaseException:
            executor.shutdown(wait=False)  # cancels what has not finished
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def describe_dask(executor: Executor) -> dict[str, Any]:
    """Scheduler address and workers of a Dask executor, for the manifest."""
    client = getattr(executor, "_client", None)
    if client is None:
        return {}
    info = client.scheduler_info()
    return {"scheduler": client.scheduler.address, "workers": len(info.get("workers", {}))}


@contextmanager
def open_executor(backend: str = "local", workers: int | None = None,
                  scheduler: str | None = None) -> Iterator[Executor]:
    """The executor a sweep asks for by name: "local" (process pool) or "dask"."""
    if scheduler is not None and backend != "dask":
        raise ExecutorError("--scheduler needs --backend dask")
    if backend == "local":
        with local_executor(workers) as ex:
            yield ex
    elif backend == "dask":
        with dask_executor(scheduler, workers) as ex:
            yield ex
    else:
        raise ExecutorError(f"unknown backend {backend!r} (choose from {', '.join(BACKENDS)})")
