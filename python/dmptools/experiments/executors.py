"""Where a reproduction's steps run: local worker processes (the default), or the tasks of a Ray
cluster (``reproduce --executor ray [--address ADDR]``, ``pip install "dmptools[cluster]"``).

Both give the runner a ``concurrent.futures.Future`` per step, so that reuse, the order of work,
failure isolation and the report are the runner's alone, whatever runs the steps. A step always
starts in an empty folder (:func:`run_step` clears it first, on whichever machine runs it), so a
step killed on a worker and retried there or elsewhere never finds half of an earlier attempt;
the runner writes the step's marker only after a result came back.
"""

from __future__ import annotations

import os
import shutil
import time
from concurrent.futures import Future, ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from dmptools.parallel import check_parallel, stop_workers

EXECUTORS = ("local", "ray")
RAY_RETRIES = 2  # attempts after a worker died (a machine lost, a process killed); an exception is not retried


def _threads(threads: int) -> None:
    os.environ["OMP_NUM_THREADS"] = str(threads)
    import torch

    torch.set_num_threads(threads)


def _worker_init(threads: int) -> None:
    """A local worker with ``threads`` torch threads that dies with the reproduction (Linux), so
    that a killed run leaves no orphan writing into the folders the next run redoes."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    _threads(threads)


def run_step(kind: str, config: dict, folder: str) -> tuple[dict, float]:
    """Runs one step in ``folder``, emptied first (a link or file there is removed, never followed);
    returns (result, seconds)."""
    from dmptools.experiments.steps import KINDS

    path = Path(folder)
    if path.is_symlink() or path.is_file():
        path.unlink()  # the link itself, never what it points to
    shutil.rmtree(path, ignore_errors=True)
    path.mkdir(parents=True)
    t0 = time.perf_counter()
    result = KINDS[kind](config, path)
    return result, time.perf_counter() - t0


def _ray_step(kind: str, config: dict, folder: str, threads: int) -> tuple[dict, float]:
    _threads(threads)
    return run_step(kind, config, folder)


class LocalExecutor:
    """``jobs`` spawned worker processes of ``threads`` torch threads each."""

    def __init__(self, jobs: int, threads: int):
        self.pool = ProcessPoolExecutor(jobs, mp_context=get_context("spawn"), initializer=_worker_init,
                                        initargs=(threads,))

    def submit(self, kind: str, config: dict, folder: str) -> Future:
        return self.pool.submit(run_step, kind, config, folder)

    def close(self) -> None:
        self.pool.shutdown()

    def stop(self) -> None:
        stop_workers(self.pool)


class RayExecutor:
    """Each step a Ray task of ``threads`` CPUs (and ``gpus`` GPUs for a training step), retried
    where its worker died. ``address`` None: a local Ray instance of ``jobs`` x ``threads`` CPUs,
    shut down afterwards; else the cluster there ("auto": the one this machine belongs to)."""

    def __init__(self, jobs: int, threads: int, address: str | None = None, gpus: float = 0.0):
        try:
            import ray
        except ImportError as e:
            raise ImportError('--executor ray needs Ray: pip install "dmptools[cluster]"') from e
        self.ray, self.threads, self.gpus = ray, threads, gpus
        self.own = address is None
        if not ray.is_initialized():
            options = {"num_cpus": jobs * threads} if self.own else {"address": address}
            ray.init(**options, include_dashboard=False, log_to_driver=False, configure_logging=False)
        else:
            self.own = False
        self.remote = ray.remote(_ray_step)
        self.refs: list = []

    def submit(self, kind: str, config: dict, folder: str) -> Future:
        gpus = self.gpus if kind == "train" else 0
        ref = self.remote.options(num_cpus=self.threads, num_gpus=gpus, max_retries=RAY_RETRIES,
                                  retry_exceptions=False, name=f"dmptools-{Path(folder).name}").remote(
            kind, config, folder, self.threads)
        self.refs.append(ref)
        return ref.future()

    def close(self) -> None:
        if self.own:
            self.ray.shutdown()

    def stop(self) -> None:
        for ref in self.refs:
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # finished or gone already
                pass
        self.close()


def check_executor(name: str, jobs: int, threads: int, address: str | None = None, gpus: float = 0.0,
                   error: type[Exception] = ValueError) -> None:
    """Refuses, before any work, an unknown executor, options of the other executor, and more
    processes than this machine takes (jobs x threads are processes here unless a cluster's
    ``address`` is given: there its own resources bound them)."""
    if name not in EXECUTORS:
        raise error(f"unknown executor {name!r}; choose {' or '.join(EXECUTORS)}")
    if name == "local" and (address is not None or gpus):
        raise error("--address and --gpus-per-training are options of --executor ray")
    if isinstance(gpus, bool) or not isinstance(gpus, (int, float)) or not 0 <= gpus <= 64:
        raise error(f"--gpus-per-training must be a number of GPUs from 0 to 64, got {gpus!r}")
    if address is None:
        check_parallel("jobs", jobs, error)
    check_parallel("threads", threads, error)


def make_executor(name: str, jobs: int, threads: int, address: str | None = None, gpus: float = 0.0):
    """The executor ``name`` (checked by :func:`check_executor`)."""
    check_executor(name, jobs, threads, address, gpus)
    if name == "local":
        return LocalExecutor(jobs, threads)
    return RayExecutor(jobs, threads, address, gpus)
