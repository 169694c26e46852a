"""``uavtl reproduce``: the job graph, skip/resume, the local pool, Ray, Ctrl-C and the command,
on a tiny scenario with a few-episode profile (real jobs) or a fake executor (graph logic)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from tests.test_training import SCENARIO, SMALL
from uavtl_cli.config.scenario import resolve
from uavtl_cli.errors import BadInputError
from uavtl_cli.reproduce import graph as graph_module
from uavtl_cli.reproduce import jobs as jobs_module
from uavtl_cli.reproduce.backends import InlineBackend, LocalBackend
from uavtl_cli.reproduce.graph import build_graph, plan, priorities
from uavtl_cli.reproduce.jobs import Job, execute, output_state, write_job_file
from uavtl_cli.reproduce.profiles import PROFILES, TRANSFER_OPTIONS, Profile
from uavtl_cli.reproduce.runner import (
    DONE,
    FAILED,
    FINISHED_BEFORE,
    INTERRUPTED,
    SKIPPED,
    reproduce,
    run_graph,
)

TRAIN = {k: v for k, v in SMALL.items() if k not in ("episodes", "final_eval_episodes")}
TINY = Profile(
    "tiny",
    episodes=12,
    sweep_episodes=12,
    eval_episodes=20,
    envs=("tiny",),
    sweep_env="tiny",
    sweep_d_th=(0, 10),  # 10 is the scenario's d_th: that point is the teacher itself
    ablations=(),  # test_graph_dependencies_and_names adds them
    training=TRAIN,
    transfer={**TRANSFER_OPTIONS, "prefill_episodes": 10},
)
SCENARIOS = {"tiny": resolve(SCENARIO, "test")}
TINY_ABLATIONS = ("weights", "advice", "prefill")


def _jobs(profile: Profile = TINY, seeds: int = 1) -> list[Job]:
    return build_graph(profile, seeds=seeds, scenarios=SCENARIOS)


def _calls(workdir: Path) -> list[tuple[str, str, int]]:
    path = workdir / "calls.log"
    if not path.is_file():
        return []
    return [(a, b, int(c)) for a, b, c in (line.split() for line in path.read_text().splitlines())]


def fake_execute(job: Job, workdir: Path) -> dict:
    """Leaves what the real job would (run folder files, job files), without training; logs
    each call with the state it found. ``fail-NAME`` in the workdir makes that job write a
    checkpoint and fail; ``slow`` makes run jobs sleep (for the interrupt test)."""
    state = output_state(job, workdir)
    with open(workdir / "calls.log", "a") as f:
        f.write(f"{job.id} {state} {os.getpid()}\n")
    root = workdir / job.output
    if job.kind == "city":
        return execute(job, workdir)  # tiny: a fraction of a second, and later jobs need it
    if job.kind in ("train", "transfer"):
        if state == "restart":
            shutil.rmtree(root)
        write_job_file(job, root)
        (root / "checkpoints").mkdir(exist_ok=True)
        (root / "checkpoints" / "latest.pt").write_bytes(b"fake")
        if (workdir / f"fail-{job.name}").exists():
            raise RuntimeError(f"boom in {job.name}")
        if (workdir / "slow").exists():
            time.sleep(60)
        row = {"success_rate": 0.5, "normalized_success": 0.6, "run": job.name}
        (root / "final_eval.json").write_text(json.dumps({"rows": [row]}))
        return {"summary": "fake"}
    write_job_file(job, root)
    return {"summary": "fake"}


def test_graph_dependencies_and_names():
    with_ablations = Profile(**{**TINY.__dict__, "ablations": TINY_ABLATIONS})
    jobs = {j.id: j for j in _jobs(with_ablations, seeds=2)}
    order = list(jobs)
    for job in jobs.values():  # dependency order
        assert all(order.index(d) < order.index(job.id) for d in job.deps), job.id
    assert jobs["train:tiny-robust-sub6-s1"].deps == ("city:tiny",)
    assert jobs["train:tiny-dueling-mmwave-scratch-s0"].config["band"] == "mmwave"
    tl = jobs["transfer:tiny-robust-tl-s1"]
    assert (
        tl.deps == ("train:tiny-robust-sub6-s1",) and tl.config["teacher"] == "tiny-robust-sub6-s1"
    )
    assert tl.config["training"]["algo"] == "robust" and tl.config["training"]["seed"] == 1
    assert tl.config["training"]["robust"]["init_steps"] == 0  # weights transferred
    # the d_th sweep: 0 is its own run; 10 (the scenario's) is the teacher, not a second run
    sweep = jobs["train:tiny-dueling-dth0-s0"]
    assert sweep.config["scenario"]["mission"]["failure_budget"] == 0
    assert "train:tiny-dueling-dth10-s0" not in jobs
    # ablations: one transfer option off each, robust teachers only
    no_weights = jobs["transfer:tiny-robust-tl-no-weights-s0"]
    assert no_weights.deps == ("train:tiny-robust-sub6-s0",)
    assert no_weights.config["transfer"]["weights"] is False
    assert no_weights.config["training"]["robust"]["init_steps"] > 0  # no weights: own init
    assert jobs["transfer:tiny-robust-tl-no-advice-s1"].config["transfer"]["advice"] is False
    assert jobs["transfer:tiny-robust-tl-no-prefill-s1"].config["transfer"]["prefill"] is False
    assert not any(j.startswith("transfer:tiny-dueling-tl-no-") for j in jobs)
    ablations = {f"transfer:tiny-robust-tl-no-{o}-s{s}" for o in TINY_ABLATIONS for s in (0, 1)}
    ev = jobs["eval:tiny-mmwave-dth10"]
    assert set(ev.deps) == {
        "city:tiny",
        *(f"train:tiny-{a}-mmwave-scratch-s{s}" for a in ("robust", "dueling") for s in (0, 1)),
        *(f"transfer:tiny-{a}-tl-s{s}" for a in ("robust", "dueling") for s in (0, 1)),
        *ablations,
    }
    assert set(jobs["eval:tiny-sub6-dth0"].config["runs"]) == {
        f"tiny-{a}-dth0-s{s}" for a in ("robust", "dueling") for s in (0, 1)
    }
    report = jobs["report:report"]
    assert set(report.deps) == {j for j in jobs if j.startswith("eval:")}
    # algos x seeds x (teacher, scratch, tl, dth0) + the robust ablations
    assert len(report.config["runs"]) == 2 * 2 * 4 + len(ablations)
    prio = priorities(list(jobs.values()))  # teachers lead a longer chain than baselines
    assert prio["train:tiny-robust-sub6-s0"] > prio["train:tiny-robust-mmwave-scratch-s0"]
    assert build_graph(TINY, scenarios=SCENARIOS) == build_graph(TINY, scenarios=SCENARIOS)
    with pytest.raises(BadInputError, match="unknown env 'nope'"):
        build_graph(TINY, envs=["nope"], scenarios=SCENARIOS)


def test_skip_finished_and_resume_unfinished(tmp_path):
    jobs = _jobs()
    (tmp_path / "fail-tiny-robust-sub6-s0").touch()
    first = run_graph(plan(jobs, tmp_path), tmp_path, InlineBackend(), fake_execute, quiet=True)
    state = {r.job.id: r for r in first.records}
    assert state["train:tiny-robust-sub6-s0"].state == FAILED
    assert "boom" in state["train:tiny-robust-sub6-s0"].error
    log = tmp_path / "logs" / "reproduce" / "train-tiny-robust-sub6-s0.log"
    assert "Traceback" in log.read_text()
    for dep in ("transfer:tiny-robust-tl-s0", "eval:tiny-sub6-dth10", "report:report"):
        assert state[dep].state == SKIPPED, dep
    assert state["transfer:tiny-dueling-tl-s0"].state == DONE
    assert len(first.failures) == 1 and not first.ok

    # the failed run left a checkpoint: resumed; finished jobs are skipped
    (tmp_path / "fail-tiny-robust-sub6-s0").unlink()
    (tmp_path / "calls.log").unlink()
    second_plan = plan(jobs, tmp_path)
    assert second_plan.state["train:tiny-robust-sub6-s0"] == "resume"
    assert second_plan.state["train:tiny-dueling-sub6-s0"] == "done"
    second = run_graph(second_plan, tmp_path, InlineBackend(), fake_execute, quiet=True)
    assert second.ok
    assert [c[:2] for c in _calls(tmp_path)] == [
        ("train:tiny-robust-sub6-s0", "resume"),
        ("transfer:tiny-robust-tl-s0", "new"),
        ("eval:tiny-sub6-dth10", "new"),
        ("eval:tiny-mmwave-dth10", "new"),
        ("report:report", "new"),
    ]

    # all finished: nothing runs
    (tmp_path / "calls.log").unlink()
    third = run_graph(plan(jobs, tmp_path), tmp_path, InlineBackend(), fake_execute, quiet=True)
    assert third.ok and _calls(tmp_path) == []
    assert all(r.state == FINISHED_BEFORE for r in third.records)

    # a killed run (checkpoint, no final evaluation) resumes; its tables and the report are
    # redone; a run folder without a checkpoint is restarted
    (tmp_path / "runs" / "tiny-dueling-mmwave-scratch-s0" / "final_eval.json").unlink()
    shutil.rmtree(tmp_path / "runs" / "tiny-robust-dth0-s0" / "checkpoints")
    (tmp_path / "runs" / "tiny-robust-dth0-s0" / "final_eval.json").unlink()
    fourth_plan = plan(jobs, tmp_path)
    pending = {j.id: fourth_plan.state[j.id] for j in fourth_plan.pending}
    assert pending == {
        "train:tiny-dueling-mmwave-scratch-s0": "resume",
        "train:tiny-robust-dth0-s0": "restart",
        "eval:tiny-mmwave-dth10": "restart",
        "eval:tiny-sub6-dth0": "restart",
        "report:report": "restart",
    }
    assert run_graph(fourth_plan, tmp_path, InlineBackend(), fake_execute, quiet=True).ok


def test_a_run_made_with_other_settings_is_an_error(tmp_path):
    run_graph(plan(_jobs(), tmp_path), tmp_path, InlineBackend(), fake_execute, quiet=True)
    longer = Profile(**{**TINY.__dict__, "episodes": 13})
    with pytest.raises(BadInputError) as err:
        plan(build_graph(longer, scenarios=SCENARIOS), tmp_path)
    message = str(err.value)
    assert "runs/tiny-robust-sub6-s0 was made with other settings" in message
    assert "training.episodes: 13 here, 12 stored" in message and "\n" not in message


def test_a_foreign_folder_without_a_checkpoint_is_not_replaced(tmp_path):
    """A folder at a job's output that the sweep did not make (no job file, another config)
    is an error, not a folder to restart; an empty one is restarted."""
    folder = tmp_path / "runs" / "tiny-robust-sub6-s0"
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump({"band": "sub6", "training": {}}))
    (folder / "notes.txt").write_text("hand-made")
    with pytest.raises(BadInputError, match="runs/tiny-robust-sub6-s0 was made with other"):
        plan(_jobs(), tmp_path)
    assert (folder / "notes.txt").read_text() == "hand-made"
    shutil.rmtree(folder)
    folder.mkdir()
    assert plan(_jobs(), tmp_path).state["train:tiny-robust-sub6-s0"] == "restart"


@pytest.mark.slow
def test_real_jobs_on_two_local_workers(tmp_path):
    summary = reproduce(tmp_path, TINY, workers=2, quiet=True, scenarios=SCENARIOS)
    assert summary.ok, [(r.job.id, r.error) for r in summary.failures]
    assert summary.count(DONE) == len(summary.records) == 13
    for name in ("tiny-robust-sub6-s0", "tiny-dueling-tl-s0", "tiny-robust-dth0-s0"):
        row = json.loads((tmp_path / "runs" / name / "final_eval.json").read_text())["rows"][0]
        assert row["episodes"] == 20 and row["run"] == name
        stored = json.loads((tmp_path / "runs" / name / "job.json").read_text())
        assert stored["config"]["training"]["episodes"] == 12
    table = json.loads((tmp_path / "eval/reproduce/tiny-mmwave-dth10/eval.json").read_text())
    assert [r["policy"] for r in table["rows"]][:3] == ["oracle", "greedy", "random"]
    assert len(table["rows"]) == 3 + 4
    assert (tmp_path / "report" / "index.md").is_file()
    again = reproduce(tmp_path, TINY, workers=2, quiet=True, scenarios=SCENARIOS)
    assert again.ok and again.count(FINISHED_BEFORE) == 13


@pytest.mark.slow
def test_two_workers_run_side_by_side_and_ctrl_c_stops_cleanly(tmp_path):
    jobs = _jobs()
    (tmp_path / "slow").touch()  # run jobs sleep: Ctrl-C comes while two of them run
    stop = threading.Event()

    def ctrl_c_when_two_run() -> None:
        while not stop.wait(0.1):
            if sum(c[0].startswith("train") for c in _calls(tmp_path)) >= 2:
                time.sleep(0.5)  # both have written their checkpoint
                os.kill(os.getpid(), signal.SIGINT)
                return

    watcher = threading.Thread(target=ctrl_c_when_two_run, daemon=True)
    watcher.start()
    try:
        summary = run_graph(plan(jobs, tmp_path), tmp_path, LocalBackend(2), fake_execute, True)
    finally:
        stop.set()
        watcher.join()
    assert summary.interrupted and summary.count(INTERRUPTED) == 2
    pids = {pid for _, _, pid in _calls(tmp_path) if pid != os.getpid()}
    assert len(pids) == 2  # two worker processes, neither of them this one
    (tmp_path / "slow").unlink()
    resumed = run_graph(plan(jobs, tmp_path), tmp_path, InlineBackend(), fake_execute, True)
    assert resumed.ok
    states = [s for job_id, s, _ in _calls(tmp_path) if job_id.startswith(("train", "transfer"))]
    assert states.count("resume") == 2  # the two interrupted runs had written a checkpoint


WORKER_COMPILES = """
from uavtl_cli.reproduce.jobs import single_threaded
single_threaded()  # what a sweep worker does first
import numba
import numpy as np

@numba.njit(parallel=True, cache=True)
def total(x):
    s = 0.0
    for i in numba.prange(x.shape[0]):
        s += x[i]
    return s

print(numba.config.NUMBA_NUM_THREADS, total(np.ones(8)))
"""


@pytest.mark.slow
def test_a_worker_compiles_with_a_cold_cache_and_no_thread_variable(tmp_path):
    """A fresh worker whose environment does not set NUMBA_NUM_THREADS (a user's shell) and whose
    compile cache is empty (a fresh machine) compiles a parallel kernel. Until 2026-12-24
    single_threaded imported Numba (through the agent module) before it set the variable, so
    every compile in a worker failed and a cold `uavtl reproduce` failed all its runs."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(Path.cwd()), env.get("PYTHONPATH")]))
    (tmp_path / "kernel.py").write_text(WORKER_COMPILES)
    out = subprocess.run(
        [sys.executable, str(tmp_path / "kernel.py")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr.strip().splitlines()[-1:]
    assert out.stdout.split() == ["1", "8.0"]


@pytest.mark.slow
def test_ray_backend_in_local_mode(tmp_path):
    pytest.importorskip("ray")
    dueling = Profile(**{**TINY.__dict__, "algos": ("dueling",)})
    summary = reproduce(
        tmp_path, dueling, workers=2, backend="ray", quiet=True, scenarios=SCENARIOS
    )
    assert summary.ok, [(r.job.id, r.error) for r in summary.failures]
    assert summary.backend == "ray" and summary.count(DONE) == 9
    assert (tmp_path / "runs" / "tiny-dueling-tl-s0" / "final_eval.json").is_file()
    assert (tmp_path / "report" / "index.md").is_file()


@pytest.mark.slow
def test_command_reports_failures_in_one_line_each(tmp_path, monkeypatch):
    from uavtl_cli.cli.main import cli

    monkeypatch.setitem(PROFILES, "quick", TINY)
    monkeypatch.setattr(graph_module, "default_scenario", SCENARIOS.__getitem__)
    monkeypatch.setattr(jobs_module, "execute", fake_execute)
    (tmp_path / "fail-tiny-dueling-sub6-s0").touch()
    (tmp_path / "fail-tiny-robust-mmwave-scratch-s0").touch()
    args = ["reproduce", "--envs", "tiny", "--workers", "1", "--quiet", "--workdir", str(tmp_path)]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 3, lines
    assert lines[0].startswith("failed: train:tiny-robust-mmwave-scratch-s0: RuntimeError: boom")
    assert lines[1].startswith("failed: train:tiny-dueling-sub6-s0: RuntimeError: boom in")
    assert "(traceback: " in lines[0]
    assert lines[2].startswith("error: 2 job(s) failed and 4 were skipped")
    assert "Traceback" not in result.output
    assert "skipped" in result.stdout and "failed" in result.stdout  # the state table
    print(result.stdout)
    for marker in tmp_path.glob("fail-*"):
        marker.unlink()
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    dry = CliRunner().invoke(
        cli, ["reproduce", "--envs", "tiny", "--dry-run", "--workdir", str(tmp_path)]
    )
    assert dry.exit_code == 0 and "13 done" in dry.stdout


@pytest.mark.slow
def test_a_run_made_by_hand_with_the_default_curriculum_is_reused(tmp_path):
    """A run folder without a job file (made by ``uavtl train``) stores its curriculum resolved
    (0.3 for robust, a threshold in moves); the job holds null for both and still matches."""
    jobs = {j.id: j for j in _jobs()}
    execute(jobs["city:tiny"], tmp_path)
    job = jobs["train:tiny-robust-sub6-s0"]
    assert job.config["training"]["long_start_share"] is None
    execute(job, tmp_path)
    (tmp_path / job.output / "job.json").unlink()
    stored = yaml.safe_load((tmp_path / job.output / "config.yaml").read_text())["training"]
    assert stored["long_start_share"] == 0.3 and isinstance(stored["long_start_min_steps"], int)
    assert jobs_module.stored_config_problem(job, tmp_path) is None
    uniform = {**job.config["training"], "long_start_share": 0.0}
    other = Job(job.id, job.kind, job.output, {**job.config, "training": uniform}, job.deps)
    problem = jobs_module.stored_config_problem(other, tmp_path)
    assert "training.long_start_share: 0.0 here, 0.3 stored" in problem


def test_a_second_sweep_on_one_work_directory_is_refused(tmp_path):
    """Two sweeps would train the same run folders at once; the second stops before any job."""
    from uavtl_cli.reproduce.runner import workdir_lock

    busy = rf"another uavtl reproduce .*\(pid {os.getpid()}\)"
    with workdir_lock(tmp_path), pytest.raises(BadInputError, match=busy):
        reproduce(tmp_path, TINY, workers=1, quiet=True, scenarios=SCENARIOS)
    assert not (tmp_path / "runs").exists()
