"""One unit of work of a sweep: a city, training, transfer, evaluation or report job.

A job is a pure function of its resolved config and its output folder (plus the city cache):
``execute(job, workdir)`` looks at what the folder already holds and finishes it (a run with a
checkpoint is resumed, a run folder without one is restarted, a finished one is left alone), so
a sweep can be killed at any moment and run again. Jobs are plain data, so they travel to
worker processes and Ray tasks unchanged. (One module past 400 lines: each job kind's
execution sits beside the others, so that their resume rules read as one table.)
"""

from __future__ import annotations

import json
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavtl_cli.config.training import POLICY_PROCESS_ENV  # imports neither torch nor Numba
from uavtl_cli.errors import BadInputError, UavtlError

KINDS = ("city", "train", "transfer", "eval", "report")
JOB_FILE = "job.json"  # the job's kind and resolved config, stored in its output folder


@dataclass(frozen=True)
class Job:
    """``output`` is relative to the work directory; ``deps`` are ids of other jobs."""

    id: str
    kind: str
    output: str
    config: dict = field(compare=False)
    deps: tuple[str, ...] = ()
    cost: float = 1.0  # relative run time, for scheduling the critical path first

    @property
    def name(self) -> str:
        return self.id.split(":", 1)[1]


@dataclass
class Outcome:
    """What a job returned, or the one-line error and the traceback of why it failed."""

    ok: bool
    summary: str = ""
    result: dict = field(default_factory=dict)
    error: str = ""
    traceback: str = ""
    seconds: float = 0.0


Executor = Callable[[Job, Path], dict]


class JobFailed(UavtlError):
    """A job that could not complete (the message is its one line in the summary)."""


# -- stored configs -------------------------------------------------------------------------


def plain(data: Any) -> Any:
    """The JSON form of a config (tuples become lists, paths strings), so stored and new
    configs compare and results cross process boundaries as plain data."""
    return json.loads(json.dumps(data, default=str))


def write_job_file(job: Job, folder: Path) -> None:
    from uavtl_cli.io import atomic_write_text

    record = {"id": job.id, "kind": job.kind, "config": plain(job.config)}
    atomic_write_text(folder / JOB_FILE, json.dumps(record, indent=2, sort_keys=True) + "\n")


def read_job_config(folder: Path) -> dict | None:
    try:
        return json.loads((folder / JOB_FILE).read_text(encoding="utf-8"))["config"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def first_difference(a: Any, b: Any, prefix: str = "") -> str | None:
    """The first dotted key where two configs differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [k for k in b if k not in a]:
            where = f"{prefix}.{key}" if prefix else str(key)
            if key not in a or key not in b:
                return f"{where}: {'missing' if key not in a else 'set'} here"
            diff = first_difference(a[key], b[key], where)
            if diff:
                return diff
        return None
    if a != b:
        return f"{prefix or 'config'}: {_short(a)} here, {_short(b)} stored"
    return None


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def stored_config_problem(job: Job, workdir: Path) -> str | None:
    """Why an existing run folder cannot be reused for ``job`` (None when it can).

    The job file is authoritative; a run made by hand (``uavtl train --name ...``) without one
    is accepted when its config.yaml has the job's scenario, training config and band. A
    folder to restart (no checkpoint) is checked the same way unless it is empty, so that a
    sweep replaces only what an earlier sweep of the same job left."""
    root = Path(workdir) / job.output
    state = run_state(root)
    if state == "new" or (state == "restart" and root.is_dir() and not any(root.iterdir())):
        return None
    want = plain(job.config)
    stored = read_job_config(root)
    if stored is None:
        try:
            import yaml

            data = yaml.safe_load((root / "config.yaml").read_text(encoding="utf-8")) or {}
        except (OSError, ValueError):
            data = {}
        stored = {k: plain(data.get(k)) for k in ("scenario", "training", "band")}
        want = {k: want.get(k) for k in ("scenario", "training", "band")}
        want["training"] = _resolved_like_a_run(want, Path(workdir))
    diff = first_difference(want, stored)
    if diff is None:
        return None
    return f"{job.output} was made with other settings ({diff}); remove it or use another --workdir"


def _resolved_like_a_run(want: dict, workdir: Path) -> Any:
    """The job's training config as a run stores it: ``run_training`` resolves the curriculum's
    nulls for its world (uavtl_cli.training.curriculum), so a run made by hand holds numbers
    where the job holds null. Left as it is when the job's city map cannot be read."""
    from uavtl_cli.maps.cache import default_map_path, read_city_map
    from uavtl_cli.sim.world import world_from_city
    from uavtl_cli.training.curriculum import resolve_long_starts

    tcfg, scenario = want.get("training"), want.get("scenario")
    if not isinstance(tcfg, dict) or not isinstance(scenario, dict):
        return tcfg
    try:
        city = read_city_map(default_map_path(workdir, scenario), scenario, [want["band"]])
        return plain(resolve_long_starts(tcfg, world_from_city(city, want["band"])))
    except (UavtlError, KeyError):
        return tcfg


# -- state of an output ---------------------------------------------------------------------


def run_state(root: Path) -> str:
    """done (final evaluation written), resume (a checkpoint), restart (a folder without a
    checkpoint: nothing worth keeping) or new."""
    root = Path(root)
    if (root / "final_eval.json").is_file():
        return "done"
    if (root / "checkpoints" / "latest.pt").is_file():
        return "resume"
    if root.exists():
        return "restart"
    return "new"


def city_done(path: Path, scenario: dict, bands: tuple[str, ...] = ("sub6", "mmwave")) -> bool:
    """A map file built for this scenario with these bands (attributes only: cheap; the build
    job itself validates the whole file)."""
    if not Path(path).is_file():
        return False
    try:
        import h5py

        from uavtl_cli.config.scenario import config_hash

        with h5py.File(path, "r") as f:
            stored = str(f.attrs.get("config_sha256", ""))
            have = set(str(f.attrs.get("bands", "")).split(","))
        return stored == config_hash(scenario) and set(bands) <= have
    except (OSError, ValueError, KeyError):
        return False


def output_state(job: Job, workdir: Path) -> str:
    """done / resume / restart / new, from the output alone (dependencies are the graph's)."""
    out = Path(workdir) / job.output
    if job.kind == "city":
        return "done" if city_done(out, job.config["scenario"]) else "new"
    if job.kind in ("train", "transfer"):
        return run_state(out)
    done = read_job_config(out) == plain(job.config)
    return "done" if done else ("restart" if out.exists() else "new")


# -- the executors --------------------------------------------------------------------------


def _run_dir(job: Job, workdir: Path):
    """Prepare the run folder: resume it, restart it or create it (refusing a foreign one)."""
    from uavtl_cli.training.api import prepare_run
    from uavtl_cli.training.runs import clear_replaced

    problem = stored_config_problem(job, workdir)
    if problem:
        raise BadInputError(problem)
    state = run_state(Path(workdir) / job.output)
    run = prepare_run(
        Path(workdir),
        job.name,
        resume=state == "resume",
        force=state == "restart",
        replace_foreign=True,  # its own folder: stored_config_problem checked it above
    )
    run = clear_replaced(run)  # the job's own folder (checked above): the job file goes in next
    if state != "resume" or read_job_config(run.root) is None:
        write_job_file(job, run.root)
    return run, state == "resume"


def _final_row(root: Path) -> dict:
    """The final evaluation of a run that ``run_state`` calls done."""
    from uavtl_cli.training.runs import RunDir

    row = RunDir(root).read_final_eval()
    if row is None:
        raise BadInputError(f"{root}: no final_eval.json")
    return row


def _row_summary(row: dict) -> str:
    norm = row.get("normalized_success")
    text = f"success {row['success_rate']:.3f}"
    return text + (f", normalised {norm:.3f}" if norm is not None else "")


def describe_finished(job: Job, workdir: Path) -> str:
    """The result line of a job finished by an earlier sweep (for the state table)."""
    if job.kind in ("train", "transfer"):
        try:
            return _row_summary(_final_row(Path(workdir) / job.output))
        except (BadInputError, KeyError, TypeError):
            return ""
    return "reused" if job.kind == "city" else job.output


def run_city(job: Job, workdir: Path) -> dict:
    from uavtl_cli.maps.cache import ensure_city_map

    _, what = ensure_city_map(
        job.config["scenario"], Path(workdir) / job.output, ["sub6", "mmwave"]
    )
    return {"summary": what}


def run_train(job: Job, workdir: Path) -> dict:
    from uavtl_cli.training.api import run_training

    root = Path(workdir) / job.output
    if run_state(root) == "done" and not stored_config_problem(job, workdir):
        return {"summary": _row_summary(_final_row(root)), "row": _final_row(root)}
    run, resume = _run_dir(job, workdir)
    cfg = job.config
    options = _run_options(job, resume)
    row = run_training(run, cfg["scenario"], cfg["training"], cfg["band"], **options)
    return _finished(job, row, "training")


def run_transfer_job(job: Job, workdir: Path) -> dict:
    try:
        from uavtl_cli.transfer.api import run_transfer
    except ImportError:
        raise JobFailed(
            "transfer is not available in this uavtl (uavtl_cli.transfer.api)"
        ) from None
    from uavtl_cli.training.runs import RunDir, runs_root

    root = Path(workdir) / job.output
    if run_state(root) == "done" and not stored_config_problem(job, workdir):
        return {"summary": _row_summary(_final_row(root)), "row": _final_row(root)}
    run, resume = _run_dir(job, workdir)
    cfg = job.config
    teacher = RunDir(runs_root(Path(workdir)) / cfg["teacher"])
    options = _run_options(job, resume)
    row = run_transfer(run, teacher, cfg["training"], cfg["transfer"], cfg["band"], **options)
    return _finished(job, row, "transfer")


def _run_options(job: Job, resume: bool) -> dict:
    """How a sweep's worker trains a run: on the CPU, quietly, under the job's preset."""
    return {"device": "cpu", "quiet": True, "resume": resume, "learner": job.config.get("learner")}


def _finished(job: Job, row: dict | None, what: str) -> dict:
    """A run job's result; a run that stopped early (an interrupt) failed."""
    if row is None:
        raise JobFailed(f"{job.name}: {what} stopped before the last episode")
    return {"summary": _row_summary(row), "row": row}


def run_eval(job: Job, workdir: Path) -> dict:
    """The yardsticks of one (city, band, d_th) beside the final evaluations of its runs.

    Every run's final evaluation already used the standard starts of this city and band with
    the same number of episodes, so the yardsticks here share its starts and oracle solution;
    the agents are not rolled out a second time."""
    from uavtl_cli.evaluation.evaluate import evaluate
    from uavtl_cli.evaluation.tables import write_tables
    from uavtl_cli.maps.cache import default_map_path, ensure_city_map
    from uavtl_cli.policies import YARDSTICKS, make_yardstick
    from uavtl_cli.sim.world import world_from_city
    from uavtl_cli.training.runs import runs_root

    cfg = job.config
    scenario = cfg["scenario"]
    city, _ = ensure_city_map(scenario, default_map_path(Path(workdir), scenario), [cfg["band"]])
    world = world_from_city(city, cfg["band"], cfg["d_th"])
    rows = evaluate(world, [make_yardstick(y) for y in YARDSTICKS], cfg["episodes"], cfg["seed"])
    for name in cfg["runs"]:
        rows.append(_final_row(runs_root(Path(workdir)) / name))
    out = Path(workdir) / job.output
    write_tables(
        rows, out, caption=f"Evaluation: {cfg['env']} / {cfg['band']}, d_th = {cfg['d_th']}"
    )
    write_job_file(job, out)
    return {"summary": f"{len(rows)} rows in {job.output}"}


def run_report(job: Job, workdir: Path) -> dict:
    try:
        from uavtl_cli.report.build import write_report
    except ImportError:
        raise JobFailed("report is not available in this uavtl (uavtl_cli.report.build)") from None
    from uavtl_cli.training.runs import runs_root

    out = Path(workdir) / job.output
    paths = [runs_root(Path(workdir)) / name for name in job.config["runs"]]
    result = write_report(paths, out, Path(workdir), quiet=True)
    write_job_file(job, out)
    return {"summary": f"written to {job.output}", "report": plain(result or {})}


HANDLERS: dict[str, Executor] = {
    "city": run_city,
    "train": run_train,
    "transfer": run_transfer_job,
    "eval": run_eval,
    "report": run_report,
}


def execute(job: Job, workdir: Path) -> dict:
    """Run one job to completion; returns a small JSON-able dict with a ``summary`` line."""
    return HANDLERS[job.kind](job, Path(workdir))


# -- inside a worker ------------------------------------------------------------------------


def one_thread_env() -> dict[str, str]:
    """The environment of a sweep job: one thread, and no policy process (every core already
    runs a job: a policy process per run would only oversubscribe them). Imports neither torch
    nor Numba, so that the variables can be set before either reads them."""
    one = {var: "1" for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")}
    return {**one, POLICY_PROCESS_ENV: "0"}


def single_threaded() -> None:
    """One thread per job: the sweep runs one job per core (see docs/performance.md: idle Numba
    pools of concurrent runs starve each other).

    The variables go into the environment before Numba is imported: Numba reads
    NUMBA_NUM_THREADS at import and again at every compile, and a compile that finds a value
    other than the one its pool was launched with fails ("Cannot set NUMBA_NUM_THREADS to a
    different value once the threads have been launched"), which failed every job of a sweep
    with a cold compile cache."""
    for var, value in one_thread_env().items():
        os.environ.setdefault(var, value)
    import numba
    import torch

    numba.set_num_threads(1)
    torch.set_num_threads(1)


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, UavtlError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_job(executor: Executor, job: Job, workdir: str | Path, threads: bool = True) -> Outcome:
    """Run ``executor`` on ``job`` and catch its failure, so only plain data crosses back."""
    start = time.perf_counter()
    try:
        if threads:
            single_threaded()
        result = executor(job, Path(workdir)) or {}
    except Exception as exc:  # noqa: BLE001 - a failed job is reported, never raised
        return Outcome(
            False,
            error=one_line(exc),
            traceback=traceback.format_exc(),
            seconds=time.perf_counter() - start,
        )
    return Outcome(
        True,
        summary=str(result.get("summary", "")),
        result=plain(result),
        seconds=time.perf_counter() - start,
    )
