"""Where jobs run: a local pool of worker processes, or Ray tasks.

Both take the same jobs and the same executor (a picklable ``(job, workdir) -> dict``) and hand
back ``Outcome`` objects, so the scheduler in ``runner.py`` does not know which one it drives.
"""

from __future__ import annotations

import contextlib
import os
import signal
from pathlib import Path

from uavtl_cli.errors import BadInputError
from uavtl_cli.machine import usable_cores
from uavtl_cli.reproduce.jobs import KINDS, Executor, Job, Outcome, one_thread_env, run_job

# -- local process pool ---------------------------------------------------------------------


def _die_with_parent() -> None:
    """Linux: a worker is killed when the parent dies, so no orphan keeps writing a run folder
    that a restarted sweep is about to resume."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _worker_main(conn, executor: Executor, workdir: str) -> None:
    """A worker: one job at a time from the pipe until it is closed or sent None."""
    # Ctrl-C reaches the whole process group; the parent alone decides, and terminates us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    from uavtl_cli.reproduce.jobs import single_threaded

    single_threaded()
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        conn.send((job.id, run_job(executor, job, workdir, threads=False)))


class _Worker:
    def __init__(self, ctx, executor: Executor, workdir: Path):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker_main, args=(child, executor, str(workdir)), daemon=True
        )
        self.proc.start()
        child.close()
        self.job: str | None = None


class LocalBackend:
    """``workers`` spawned processes (one job each at a time, one thread each).

    Cities are built in the parent first (``inline_kinds``): that also compiles the map kernels
    into Numba's on-disk cache, and a tiny rollout then compiles the simulator and oracle
    kernels, so the workers load compiled code instead of compiling it side by side."""

    name = "local"
    inline_kinds = frozenset({"city"})

    def __init__(self, workers: int | None = None):
        self.capacity = workers or usable_cores()
        if self.capacity < 1:
            raise BadInputError("--workers must be >= 1")
        self._workers: list[_Worker] = []

    def start(self, workdir: Path, executor: Executor, warm: list[Job] | None = None) -> None:
        import multiprocessing

        if warm:
            warm_kernels(warm, workdir)
        self._ctx = multiprocessing.get_context("spawn")
        self._executor, self._workdir = executor, Path(workdir)
        self._workers = [_Worker(self._ctx, executor, self._workdir) for _ in range(self.capacity)]

    def running(self) -> list[str]:
        return [w.job for w in self._workers if w.job]

    def submit(self, job: Job) -> None:
        worker = next(w for w in self._workers if w.job is None)
        worker.job = job.id
        worker.conn.send(job)

    def wait(self, timeout: float) -> list[tuple[str, Outcome]]:
        from multiprocessing.connection import wait

        busy = [w for w in self._workers if w.job]
        if not busy:
            return []
        wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout)
        done = []
        for w in busy:
            try:
                message = w.conn.recv() if w.conn.poll() else None
            except (EOFError, OSError):
                message = None
            if message is not None:
                done.append(message)
                w.job = None
            elif not w.proc.is_alive():
                code = w.proc.exitcode
                why = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
                done.append((w.job, Outcome(False, error=f"worker process died ({why})")))
                self._workers[self._workers.index(w)] = _Worker(
                    self._ctx, self._executor, self._workdir
                )
        return done

    def stop(self) -> None:
        """Now: the running jobs lose at most the episodes since their last checkpoint."""
        for w in self._workers:
            if w.proc.is_alive():
                w.proc.terminate()
        for w in self._workers:
            w.proc.join(5)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()
            w.job = None

    def close(self) -> None:
        for w in self._workers:
            if w.proc.is_alive() and w.job is None:
                with contextlib.suppress(BrokenPipeError, OSError):
                    w.conn.send(None)
        for w in self._workers:
            w.proc.join(10)
        self.stop()
        self._workers = []


def warm_kernels(cities: list[Job], workdir: Path) -> None:
    """Compile (or load) the simulator and oracle kernels once, in this process: a tiny greedy
    evaluation on one built city."""
    from uavtl_cli.evaluation.evaluate import evaluate
    from uavtl_cli.maps.cache import read_city_map
    from uavtl_cli.policies import make_yardstick
    from uavtl_cli.sim.world import world_from_city

    for job in cities:
        path = Path(workdir) / job.output
        if path.is_file():
            city = read_city_map(path, bands=["sub6"])
            evaluate(world_from_city(city, "sub6"), [make_yardstick("greedy")], 2, 0)
            return


# -- Ray ------------------------------------------------------------------------------------


class RayBackend:
    """Each job is a Ray task with one CPU. Without an address ``ray.init`` starts a local
    instance with ``workers`` CPUs; with one, the work directory must be on a filesystem that
    every node sees (the jobs read and write it directly)."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray  # noqa: F401
        except ImportError:
            raise BadInputError(
                "--backend ray needs Ray: pip install 'uavtl[ray]' (or pip install ray)"
            ) from None
        self.workers, self.address = workers, address
        # a local instance shares this machine's compile caches: build and warm them here first
        self.inline_kinds = frozenset() if address else frozenset({"city"})
        self.capacity = workers or usable_cores()
        self._refs: dict = {}
        self._owns = False

    def start(self, workdir: Path, executor: Executor, warm: list[Job] | None = None) -> None:
        import logging
        import sys

        import ray

        if warm and not self.address:
            warm_kernels(warm, workdir)
        if not ray.is_initialized():
            threads = one_thread_env()  # set before the worker imports Numba or torch
            kwargs: dict = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
            }
            if self.address:
                kwargs["address"] = self.address
                kwargs["runtime_env"] = {"env_vars": threads}
            else:
                # a local instance runs this interpreter's code: the same import path
                path = os.pathsep.join(p for p in sys.path if p)
                kwargs["num_cpus"] = self.capacity
                kwargs["runtime_env"] = {"env_vars": {**threads, "PYTHONPATH": path}}
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise BadInputError(f"cannot start or reach Ray ({exc})") from None
            self._owns = True
        if self.address or not self.workers:
            self.capacity = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_job)
        self._executor, self._workdir = executor, str(Path(workdir).resolve())

    def running(self) -> list[str]:
        return list(self._refs.values())

    def submit(self, job: Job) -> None:
        ref = self._task.remote(self._executor, job, self._workdir)
        self._refs[ref] = job.id

    def wait(self, timeout: float) -> list[tuple[str, Outcome]]:
        import ray

        if not self._refs:
            return []
        refs = list(self._refs)
        ready, _ = ray.wait(refs, num_returns=1, timeout=timeout)
        if ready:
            ready, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
        done = []
        for ref in ready:
            job_id = self._refs.pop(ref)
            try:
                outcome = ray.get(ref)
            except Exception as exc:  # noqa: BLE001 - a lost worker or task is a failed job
                first = str(exc).strip().splitlines()
                outcome = Outcome(
                    False, error=f"Ray: {type(exc).__name__}: {first[0] if first else ''}"
                )
            done.append((job_id, outcome))
        return done

    def stop(self) -> None:
        import ray

        for ref in list(self._refs):
            with contextlib.suppress(Exception):  # already finished or gone
                ray.cancel(ref, force=True)
        self._refs.clear()

    def close(self) -> None:
        import ray

        self.stop()
        if self._owns and ray.is_initialized():
            ray.shutdown()
        self._owns = False


# -- in this process ------------------------------------------------------------------------


class InlineBackend:
    """Every job in this process, one after another (tests and debugging: no pickling, any
    executor, tracebacks in the same process)."""

    name = "inline"
    inline_kinds = frozenset(KINDS)
    capacity = 1

    def start(self, workdir: Path, executor: Executor, warm: list[Job] | None = None) -> None:
        pass

    def running(self) -> list[str]:
        return []

    def submit(self, job: Job) -> None:  # never called: every kind runs inline
        raise NotImplementedError

    def wait(self, timeout: float) -> list[tuple[str, Outcome]]:
        return []

    def stop(self) -> None:
        pass

    def close(self) -> None:
        pass


def check_address(name: str, address: str | None) -> None:
    """A Ray address means nothing to another backend (checked for ``--dry-run`` too)."""
    if address and name != "ray":
        raise BadInputError("--ray-address needs --backend ray")


def make_backend(name: str, workers: int | None = None, address: str | None = None):
    """local, ray or inline (the last for tests; not offered by the command)."""
    if name == "inline":
        return InlineBackend()
    if name == "local":
        check_address(name, address)
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address)
    raise BadInputError(f"unknown backend '{name}' (choose from local, ray)")
