"""The scheduler: run a planned job graph on a backend, longest chain first, with one progress
bar; a failed job marks its dependents as skipped, Ctrl-C stops everything at once (the next
run resumes from the checkpoints)."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from uavtl_cli.reproduce.graph import Plan, build_graph, dependents, plan, priorities
from uavtl_cli.reproduce.jobs import Executor, Job, Outcome, describe_finished, execute, run_job
from uavtl_cli.reproduce.profiles import Profile, get_profile

LOG_DIR = "logs/reproduce"

# final states of a job in a sweep
FINISHED_BEFORE = "finished before"
DONE = "done"
FAILED = "failed"
SKIPPED = "skipped"
INTERRUPTED = "interrupted"
NOT_RUN = "not run"


@dataclass
class JobRecord:
    job: Job
    planned: str  # done / new / resume / restart
    state: str = NOT_RUN
    seconds: float = 0.0
    summary: str = ""
    error: str = ""


@dataclass
class Summary:
    """What happened to every job, in graph order."""

    profile: str
    backend: str
    records: list[JobRecord]
    interrupted: bool = False
    wall_s: float = 0.0
    results: dict[str, dict] = field(default_factory=dict)

    def count(self, state: str) -> int:
        return sum(r.state == state for r in self.records)

    @property
    def failures(self) -> list[JobRecord]:
        return [r for r in self.records if r.state == FAILED]

    @property
    def ok(self) -> bool:
        return not self.interrupted and not self.failures and not self.count(SKIPPED)


def workdir_lock(workdir: Path):
    """One sweep per work directory: two would train the same run folders at once."""
    from uavtl_cli.io import exclusive_lock

    return exclusive_lock(
        Path(workdir) / ".reproduce.lock", f"another uavtl reproduce is running on {workdir}"
    )


def _write_log(workdir: Path, job: Job, outcome: Outcome) -> Path | None:
    if not outcome.traceback:
        return None
    from uavtl_cli.io import atomic_write_text

    path = Path(workdir) / LOG_DIR / f"{job.id.replace(':', '-')}.log"
    atomic_write_text(path, f"{job.id}\n{outcome.error}\n\n{outcome.traceback}")
    return path


def run_graph(
    the_plan: Plan,
    workdir: Path,
    backend,
    executor: Executor = execute,
    quiet: bool = False,
    profile: str = "",
) -> Summary:
    """Run every pending job of ``the_plan`` on ``backend``; never raises for a failed job."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from uavtl_cli.progress import progress_bar

    t0 = time.perf_counter()
    jobs = the_plan.jobs
    records = {j.id: JobRecord(j, the_plan.state[j.id]) for j in jobs}
    succeeded = {i for i, s in the_plan.state.items() if s == "done"}
    for i in succeeded:
        records[i].state = FINISHED_BEFORE
        records[i].summary = describe_finished(records[i].job, workdir)
    remaining = [j for j in jobs if j.id not in succeeded]
    after = dependents(jobs)
    prio = priorities(jobs)
    summary = Summary(profile, backend.name, [records[j.id] for j in jobs])

    bar = progress_bar(
        quiet,
        (
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[running]}"),
        ),
    )

    def skip_dependents(job_id: str, why: str) -> None:
        stack = list(after[job_id])
        while stack:
            dep = stack.pop()
            rec = records[dep]
            if rec.state == NOT_RUN and dep not in succeeded:
                rec.state, rec.error = SKIPPED, why
                remaining[:] = [j for j in remaining if j.id != dep]
                bar.advance(task)
                stack.extend(after[dep])

    def finish(job: Job, outcome: Outcome) -> None:
        rec = records[job.id]
        rec.seconds, rec.summary = outcome.seconds, outcome.summary
        remaining[:] = [j for j in remaining if j.id != job.id]
        bar.advance(task)
        if outcome.ok:
            rec.state = DONE
            succeeded.add(job.id)
            summary.results[job.id] = outcome.result
            return
        rec.state = FAILED
        log = _write_log(workdir, job, outcome)
        rec.error = outcome.error + (f" (traceback: {log})" if log else "")
        skip_dependents(job.id, f"{job.id} failed")

    def running_text() -> str:
        names = [records[i].job.name for i in backend.running()]
        text = ", ".join(names)
        return text if len(text) <= 70 else text[:67] + "..."

    with bar:
        task = bar.add_task(
            f"reproduce {profile}".strip(), total=len(jobs), completed=len(succeeded), running=""
        )
        started = False
        current: list[str] = []  # the job running in this process
        try:
            inline = [j for j in remaining if j.kind in backend.inline_kinds]
            for job in inline:
                if all(d in succeeded for d in job.deps):
                    bar.update(task, running=job.name)
                    current[:] = [job.id]
                    finish(job, run_job(executor, job, workdir, threads=False))
                    current.clear()
            if remaining:
                cities = [j for j in jobs if j.kind == "city" and j.id in succeeded]
                backend.start(workdir, executor, warm=cities)
                started = True
            in_flight: set[str] = set()
            while remaining:
                ready = [
                    j
                    for j in remaining
                    if j.id not in in_flight and all(d in succeeded for d in j.deps)
                ]
                ready.sort(key=lambda j: -prio[j.id])
                while ready and len(in_flight) < backend.capacity:
                    job = ready.pop(0)
                    backend.submit(job)
                    in_flight.add(job.id)
                bar.update(task, running=running_text())
                if not in_flight:  # cannot happen for a checked graph; never spin
                    break
                for job_id, outcome in backend.wait(0.5):
                    in_flight.discard(job_id)
                    finish(records[job_id].job, outcome)
        except KeyboardInterrupt:
            summary.interrupted = True
            for job_id in backend.running() if started else current:
                records[job_id].state = INTERRUPTED
            if started:
                backend.stop()
        finally:
            if started:
                try:
                    backend.close()
                except KeyboardInterrupt:
                    backend.stop()
    summary.wall_s = time.perf_counter() - t0
    return summary


def reproduce(
    workdir: Path,
    profile: str | Profile = "quick",
    envs: Iterable[str] | None = None,
    seeds: int | None = None,
    workers: int | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    quiet: bool = False,
    executor: Executor | None = None,
    scenarios: dict[str, dict] | None = None,
) -> Summary:
    """Build the graph, plan it against ``workdir`` and run what is left. ``executor`` (default
    ``jobs.execute``) must be picklable by reference for the local and Ray backends."""
    from uavtl_cli.reproduce import jobs as jobs_module
    from uavtl_cli.reproduce.backends import make_backend

    executor = executor or jobs_module.execute

    prof = get_profile(profile)
    workdir = Path(workdir)
    the_backend = make_backend(backend, workers, ray_address)
    jobs = build_graph(prof, envs, seeds, scenarios)
    with workdir_lock(workdir):
        the_plan = plan(jobs, workdir)
        return run_graph(the_plan, workdir, the_backend, executor, quiet, prof.name)


def state_table(summary: Summary):
    """A rich table: one row per job with its plan, final state, time and result."""
    from rich.table import Table

    table = Table(
        title=(
            f"reproduce {summary.profile} ({summary.backend}): "
            f"{summary.count(DONE)} done, {summary.count(FINISHED_BEFORE)} finished before, "
            f"{summary.count(FAILED)} failed, {summary.count(SKIPPED)} skipped, "
            f"{summary.wall_s:.0f} s"
        )
    )
    for col in ("job", "kind", "plan", "state", "seconds", "result"):
        table.add_column(col, justify="right" if col == "seconds" else "left")
    style = {DONE: "green", FINISHED_BEFORE: "dim", FAILED: "red", SKIPPED: "yellow"}
    for rec in summary.records:
        result = rec.error if rec.state in (FAILED, SKIPPED) else rec.summary
        table.add_row(
            rec.job.name,
            rec.job.kind,
            rec.planned,
            f"[{style.get(rec.state, 'white')}]{rec.state}[/]",
            f"{rec.seconds:.1f}" if rec.seconds else "-",
            result,
        )
    return table
