"""Where a study's jobs run: a local pool of worker processes, or a Ray cluster. The same jobs give the same rows.

Both take a job (`jobs.run_job`'s dict) under a key, run it somewhere and hand back `(key, rows)` as
jobs finish (`wait`). Neither schedules anything itself: the local pool is the standard library's
`ProcessPoolExecutor` (forked processes), the cluster is Ray's task scheduler (`ray.remote`, with
Ray's own retry: a worker that dies loses only its job, retried once by Ray, then recorded as failed).

Pruning questions (`jobs.RunningErrors`) come back to the driver on a queue of the engine's own
(`multiprocessing.Manager().Queue()`, `ray.util.queue.Queue`); `serve` answers them with the
driver's decision, so the study itself never leaves the driver.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import queue as queue_mod
import socket

from ..errors import ConfigError
from .jobs import run_job

REPLY_TIMEOUT_S = 300.0  # a worker whose question the driver has not answered by then runs on (not pruned)


class Reporter:
    """A worker's end of the pruning queues: `ask(step, value)` -> the driver's answer (True: stop)."""

    def __init__(self, key, questions, answers):
        self.key, self.questions, self.answers = key, questions, answers

    def ask(self, step: int, value: float) -> bool:
        self.questions.put((self.key, step, float(value)))
        try:
            return bool(self.answers.get(timeout=REPLY_TIMEOUT_S))
        except Exception:  # the engine's own Empty (queue.Empty, ray.util.queue.Empty): no answer, run on
            return False


def _failed(job: dict, why: str) -> list[dict]:
    return [{"seed": s, "completed": False, "pruned": False, "error": why} for s in job["seeds"]]


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _context():
    """fork where there is one (POSIX): the workers start with the driver's imports (the simulation's
    take seconds per process) and share its pages; spawn elsewhere. The executor starts every worker
    before its own thread (CPython does so for fork), and a run's threads live only inside a worker."""
    return mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")


class LocalPool:
    """`workers` processes on this machine (the default engine).

    A worker that dies (a crash in native code, the OOM killer) breaks the standard library's pool
    and every job in it: the pool is then replaced and each of those jobs retried once; a job whose
    worker dies twice is recorded as failed (as Ray's `max_retries=1` does on the cluster).
    `fn` is the job function (`jobs.run_job`; a test passes one that crashes)."""

    def __init__(self, workers: int, fn=run_job):
        self.workers, self._fn = workers, fn
        self._ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=_context())
        self._mgr = None
        self._futs: dict = {}
        self._answers: dict = {}
        self._tries: dict = {}
        self.questions = None

    def _queue(self):
        if self._mgr is None:
            self._mgr = _context().Manager()
            self.questions = self._mgr.Queue()
        return self._mgr.Queue()

    def submit(self, key, job: dict, pruning: bool = False) -> None:
        rep = None
        if pruning:
            self._answers[key] = self._queue()
            rep = Reporter(key, self.questions, self._answers[key])
        self._tries[key] = 1
        self._submit(key, job, rep)

    def _submit(self, key, job, rep) -> None:
        try:
            f = self._ex.submit(self._fn, job, rep)
        except cf.process.BrokenProcessPool:
            self._renew()
            f = self._ex.submit(self._fn, job, rep)
        self._futs[f] = (key, job, rep)

    def _renew(self) -> None:
        self._ex.shutdown(wait=False, cancel_futures=True)
        self._ex = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=_context())

    @property
    def pending(self) -> int:
        return len(self._futs)

    def wait(self, timeout: float) -> list[tuple]:
        done, _ = cf.wait(list(self._futs), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out, again = [], []
        for f in done:
            key, job, rep = self._futs.pop(f)
            try:
                out.append((key, f.result()))
            except cf.process.BrokenProcessPool as e:  # a worker died: this job's, or another's in the pool
                if self._tries[key] < 2:
                    again.append((key, job, rep))
                    continue
                out.append((key, _failed(job, f"worker died twice ({type(e).__name__})")))
            except Exception as e:  # the job could not be sent or its result not read back
                out.append((key, _failed(job, f"{type(e).__name__}: {e}")))
            self._answers.pop(key, None)
        if again:
            self._renew()
            for key, job, rep in again:
                self._tries[key] += 1
                self._submit(key, job, rep)
        return out

    def serve(self, decide) -> None:
        """Answer every pruning question waiting: decide(key, step, value) -> bool."""
        if self.questions is None:
            return
        while True:
            try:
                key, step, value = self.questions.get_nowait()
            except queue_mod.Empty:
                return
            if key in self._answers:
                self._answers[key].put(bool(decide(key, step, value)))

    def close(self) -> None:
        self._ex.shutdown(wait=True, cancel_futures=True)
        if self._mgr is not None:
            self._mgr.shutdown()


INSTALL_HINT = "--cluster needs Ray: pip install 'compliant[cluster]' (or pip install 'ray[client]')"


def ray_module():
    """The `ray` module, or ConfigError saying in one line what to install."""
    try:
        import ray  # noqa: PLC0415 (optional: the cluster extra)
    except ImportError:
        raise ConfigError(INSTALL_HINT) from None
    return ray


CONNECT_TIMEOUT_S = 5.0


def check_reachable(address: str) -> None:
    """ConfigError unless `address` (ray://HOST:PORT or HOST:PORT; `auto` is Ray's to find) accepts a TCP
    connection within CONNECT_TIMEOUT_S: `ray.init` itself retries an absent cluster for minutes."""
    if address == "auto":
        return
    hostport = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = hostport.rpartition(":")
    valid = "valid: ray://HOST:PORT, HOST:PORT (a cluster's GCS address) or auto"
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--cluster {address!r} is invalid; {valid}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise ConfigError(f"--cluster {address!r}: nothing answers there ({e.strerror or e}); {valid}, of a running "
                          "Ray cluster (ray start --head)") from None


class RayPool:
    """The jobs as Ray tasks on the cluster at `address` (ray://HOST:PORT, HOST:PORT of its GCS, or auto)."""

    def __init__(self, address: str):
        ray = self.ray = ray_module()
        check_reachable(address)
        try:
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False, logging_level="ERROR")
        except Exception as e:
            raise ConfigError(f"--cluster {address!r}: cannot connect ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                              "valid: the address of a running Ray cluster (ray://HOST:PORT, HOST:PORT, or auto)") from None
        # max_retries: Ray re-runs a task whose worker died, once; an exception raised by the job itself is its row
        self._remote = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=False)(run_job)
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._refs: dict = {}
        self._answers: dict = {}
        self.questions = None

    def submit(self, key, job: dict, pruning: bool = False) -> None:
        rep = None
        if pruning:
            from ray.util.queue import Queue  # noqa: PLC0415 (optional, as above)

            if self.questions is None:
                self.questions = Queue()
            self._answers[key] = Queue()
            rep = Reporter(key, self.questions, self._answers[key])
        self._refs[self._remote.remote(job, rep)] = (key, job)

    @property
    def pending(self) -> int:
        return len(self._refs)

    def wait(self, timeout: float) -> list[tuple]:
        if not self._refs:
            return []
        done, _ = self.ray.wait(list(self._refs), num_returns=1, timeout=timeout)
        out = []
        for ref in done:
            key, job = self._refs.pop(ref)
            q = self._answers.pop(key, None)
            if q is not None:
                q.shutdown()
            try:
                out.append((key, self.ray.get(ref)))
            except Exception as e:  # the worker died twice (Ray retried once), or the task could not run
                out.append((key, _failed(job, f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}")))
        return out

    def serve(self, decide) -> None:
        if self.questions is None:
            return
        while not self.questions.empty():
            key, step, value = self.questions.get(block=False)
            if key in self._answers:
                self._answers[key].put(bool(decide(key, step, value)))

    def close(self) -> None:
        if self.questions is not None:
            self.questions.shutdown()
        self.ray.shutdown()


def make_pool(workers: int | None, cluster: str | None):
    if cluster is not None:
        return RayPool(cluster)
    return LocalPool(workers or default_workers())
