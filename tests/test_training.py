"""Training runs: folder layout, exact resume after a kill, CLI errors."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from tests.cli_helpers import cli_env, run_uavtl
from tests.worlds import TINY_SCENARIO
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.maps.builder import build_city_map
from uavtl_cli.signals import remembered_sigint
from uavtl_cli.sim.world import world_from_city
from uavtl_cli.training.loop import EPISODE_COLUMNS, Trainer, load_checkpoint
from uavtl_cli.training.runs import RunDir, write_run_files

SCENARIO = TINY_SCENARIO
SMALL = {
    "episodes": 14,
    "checkpoint_every": 5,
    "eval_every": 5,
    "eval_starts": 10,
    "final_eval_episodes": 20,
    "learning_starts": 40,
    "n_step": 3,
    "batch_size": 16,
    "robust": {
        "q_hidden": [16, 16],
        "policy_hidden": [32, 16],
        "init_steps": 20,
        "replay_size": 5000,
    },
    "dueling": {"hidden": [32, 16], "replay_size": 5000},
}


@pytest.fixture(scope="module")
def world():
    cfg = resolve(SCENARIO, "test")
    return world_from_city(build_city_map(cfg), "sub6"), cfg


def _cfg(algo, robust=None):
    cfg = {**SMALL, "algo": algo}
    if robust:
        cfg["robust"] = {**SMALL.get("robust", {}), **robust}
    return resolve_training(cfg)


def _train(root: Path, world, algo, stop_after=None, robust=None):
    w, scenario = world
    run = RunDir(root)
    tcfg = _cfg(algo, robust)
    if not run.config.exists():
        write_run_files(
            run, {"scenario": scenario, "training": tcfg, "band": "sub6", "env": "tiny"}, "x"
        )
    return Trainer(run, tcfg, w, scenario["evaluation"]).train(stop_after=stop_after)


def _logs(run: Path) -> list[dict]:
    with (run / "metrics" / "episodes.csv").open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _evals(run: Path) -> list[dict]:
    with (run / "metrics" / "evals.csv").open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("algo", "robust"),
    [
        ("robust", None),
        ("dueling", None),
        ("robust", {"cost_trace_cut": 0.0}),  # the windows' first steps are state
    ],
)
def test_resume_matches_uninterrupted_run(tmp_path, world, algo, robust):
    full = _train(tmp_path / "full", world, algo, robust=robust)
    # "killed" after 12 episodes: the last checkpoint is at 10, episodes 10-11 are logged twice
    # unless the resume cuts them back
    cut = _train(tmp_path / "cut", world, algo, 12, robust=robust)
    assert cut is None
    assert len(_logs(tmp_path / "cut")) == 12
    resumed = _train(tmp_path / "cut", world, algo, robust=robust)
    assert _logs(tmp_path / "cut") == _logs(tmp_path / "full")
    assert [r["episode"] for r in _logs(tmp_path / "full")] == [str(i) for i in range(14)]
    assert _evals(tmp_path / "cut") == _evals(tmp_path / "full")
    a = load_checkpoint(tmp_path / "full" / "checkpoints" / "latest.pt")["agent"]
    b = load_checkpoint(tmp_path / "cut" / "checkpoints" / "latest.pt")["agent"]
    for name, state in a["modules"].items():
        for key, tensor in state.items():
            assert torch.equal(tensor, b["modules"][name][key]), (name, key)
    assert a["counters"] == b["counters"]
    assert {**full, "run": None} == {**resumed, "run": None}
    assert _csv(tmp_path / "cut" / "metrics" / "select.csv") == _csv(
        tmp_path / "full" / "metrics" / "select.csv"
    )
    best_a = load_checkpoint(tmp_path / "full" / "checkpoints" / "best.pt")
    best_b = load_checkpoint(tmp_path / "cut" / "checkpoints" / "best.pt")
    assert best_a["episode"] == best_b["episode"] and best_a["score"] == best_b["score"]
    for name, state in best_a["modules"].items():
        for key, tensor in state.items():
            assert torch.equal(tensor, best_b["modules"][name][key]), (name, key)


def test_a_swallowed_sigint_stops_training_before_the_next_episode(tmp_path, world):
    """A Ctrl-C that Numba's compiler swallows (uavtl_cli/signals.py) still stops `uavtl train`
    at the next episode, as a Ctrl-C there would; the run resumes from its checkpoint."""
    w, scenario = world
    run = RunDir(tmp_path / "run")
    tcfg = _cfg("dueling")
    write_run_files(run, {"scenario": scenario, "training": tcfg, "band": "sub6", "env": "t"}, "x")

    def swallow_after_three(finished, row, recent):
        if finished == 3:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
            except KeyboardInterrupt:
                pass

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with remembered_sigint(), pytest.raises(KeyboardInterrupt):
            Trainer(run, tcfg, w, scenario["evaluation"]).train(on_episode=swallow_after_three)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert [r["episode"] for r in _logs(run.root)] == ["0", "1", "2"]


def test_long_start_share_draws_that_share_of_long_missions(tmp_path, world):
    """long_start_share = 0.5: about half the training starts are long missions on top of the
    uniform draw's own; 0 draws exactly the uniform stream of docs/model.md, section 6 (old runs
    repeat)."""
    from uavtl_cli.seeding import rng_for
    from uavtl_cli.sim.world import sample_starts

    w, scenario = world

    def draws(share, n=600):
        cfg = {**_cfg("dueling"), "long_start_share": share, "long_start_min_steps": 12}
        trainer = Trainer(RunDir(tmp_path / f"s{share}"), cfg, w, scenario["evaluation"])
        return np.vstack([trainer.draw_start() for _ in range(n)])

    uniform = draws(0.0)
    cfg0 = _cfg("dueling")
    stream = rng_for(cfg0["seed"], "train.starts")
    np.testing.assert_array_equal(
        uniform, np.vstack([sample_starts(w, 1, stream) for _ in range(600)])
    )
    p_uniform = (w.free_space_moves(uniform) >= 12).mean()
    mixed = draws(0.5)
    p_mixed = (w.free_space_moves(mixed) >= 12).mean()
    expected = 0.5 + 0.5 * p_uniform
    assert p_uniform < 0.6
    assert abs(p_mixed - expected) < 4 * np.sqrt(expected * (1 - expected) / 600)
    assert w.free_space_moves(mixed).max() <= w.max_steps


def _csv(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_best_checkpoint_keeps_the_best_scoring_weights(tmp_path, world):
    """best.pt holds the weights of the first evaluation with the highest selection score, on
    starts apart from the standard ones, and the final evaluation of those weights is in
    final_eval_best.json."""
    from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
    from uavtl_cli.training.load import load_trained

    w, scenario = world
    cfg = {**_cfg("dueling"), "select_starts": 12}
    run = RunDir(tmp_path / "b")
    write_run_files(run, {"scenario": scenario, "training": cfg, "band": "sub6", "env": "x"}, "x")
    trainer = Trainer(run, cfg, w, scenario["evaluation"])
    trainer.train()
    # after the final evaluations the trainer still holds the final weights (those of latest.pt)
    latest = load_checkpoint(run.checkpoint)["agent"]["modules"]
    for name, module in trainer.agent.modules().items():
        for key, tensor in module.state_dict().items():
            assert torch.equal(tensor, latest[name][key]), (name, key)
    rows = _csv(run.select_csv)
    assert [int(r["episode"]) for r in rows] == [0, 5, 10, 14]
    scores = [float(r["success_rate"]) for r in rows]
    first_best = scores.index(max(scores))
    assert [r["best"] for r in rows].count("1") >= 1 and rows[first_best]["best"] == "1"
    best = load_checkpoint(run.best_checkpoint)
    assert best["episode"] == int(rows[first_best]["episode"]) and best["score"] == max(scores)
    # the kept weights score what was recorded, on the selection starts
    agent, world_b, _ = load_trained(run, tmp_path, checkpoint="best")
    again = rollout(agent, world_b, trainer.select_starts, scenario["evaluation"]["seed"])
    assert float(again.success.mean()) == max(scores)
    standard = evaluation_starts(w, 20, scenario["evaluation"]["seed"])
    assert not (trainer.select_starts[:, None, :] == standard[None, :, :]).all(-1).any()
    final_best = json.loads(run.final_eval_best.read_text())["rows"][0]
    assert final_best["best_episode"] == best["episode"] and final_best["episodes"] == 20


@pytest.mark.slow
def test_run_folder_contents(tmp_path, world):
    row = _train(tmp_path / "r", world, "robust")
    run = tmp_path / "r"
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["training"]["algo"] == "robust" and config["scenario"]["name"] == "tiny"
    meta = json.loads((run / "meta.json").read_text())
    assert {"command", "seed", "city_config_sha256", "versions"} <= set(meta)
    assert {"uavtl", "torch", "numpy", "numba", "python", "cpu", "torch_cpu_capability"} <= set(
        meta["versions"]
    )
    # tests run from the checkout: the commit is recorded (None only without git)
    commit = meta["versions"]["git_commit"]
    assert commit is None or len(commit.removesuffix("+dirty")) == 40
    with (run / "metrics" / "episodes.csv").open() as f:
        assert next(csv.reader(f)) == EPISODE_COLUMNS
    final = json.loads((run / "final_eval.json").read_text())["rows"][0]
    assert final == row and final["episodes"] == 20 and final["run"] == "r"
    state = torch.load(run / "checkpoints" / "latest.pt", weights_only=True)
    assert state["agent"]["counters"]["episode"] == 14


def _scenario_file(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(SCENARIO))
    cfg = tmp_path / "small.yaml"
    cfg.write_text(yaml.safe_dump({**SMALL, "episodes": 30, "checkpoint_every": 3}))
    return p, cfg


def uavtl(*args, workdir: Path):
    return run_uavtl(*args, workdir=workdir)


@pytest.mark.slow
def test_sigkill_then_resume_matches(tmp_path):
    scen, cfg = _scenario_file(tmp_path)
    work = tmp_path / "w"
    base = ["train", "--scenario", str(scen), "--config", str(cfg), "--quiet"]
    assert uavtl(*base, "--name", "full", workdir=work).returncode == 0
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavtl_cli", *base, "--name", "cut"],
        env=cli_env(work),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    log = work / "runs" / "cut" / "metrics" / "episodes.csv"
    deadline = time.time() + 300
    while time.time() < deadline:
        if log.is_file() and len(log.read_text().splitlines()) > 8:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (work / "runs" / "cut" / "checkpoints" / "latest.pt").is_file()
    res = uavtl("train", "--name", "cut", "--resume", "--quiet", workdir=work)
    assert res.returncode == 0, res.stderr
    assert _logs(work / "runs" / "cut") == _logs(work / "runs" / "full")
    a = json.loads((work / "runs" / "full" / "final_eval.json").read_text())["rows"][0]
    b = json.loads((work / "runs" / "cut" / "final_eval.json").read_text())["rows"][0]
    assert {k: v for k, v in a.items() if k != "run"} == {k: v for k, v in b.items() if k != "run"}
    # the kept best weights evaluate from the CLI; a run without them is a one-line error
    res = uavtl("eval", "--run", "cut", "--checkpoint", "best", "--episodes", "10", workdir=work)
    assert res.returncode == 0, res.stderr
    assert "cut@best" in res.stdout
    (work / "runs" / "full" / "checkpoints" / "best.pt").unlink()
    res = uavtl("eval", "--run", "full", "--checkpoint", "best", workdir=work)
    assert res.returncode != 0 and "has no best checkpoint" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--algo", "ppo"], "'ppo' is not one of"),
        (["--name", "a/b"], "invalid run name 'a/b'"),
        (["--name", ".."], "invalid run name '..'"),
        (["--name", ".hidden"], "invalid run name '.hidden'"),
        (["--name", "-rf"], "invalid run name '-rf'"),
        (["--name", "x" * 101], "at most 100 characters"),
        (["--episodes", "-1"], "--episodes"),
        (["--resume"], "--resume needs --name"),
        (["--name", "ghost", "--resume"], "no run 'ghost' to resume"),
    ],
)
def test_train_bad_input(tmp_path, args, fragment):
    res = uavtl("train", *args, workdir=tmp_path)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:")
    assert fragment in lines[0] and "Traceback" not in res.stderr


def test_training_config_layers_defaults_then_the_file_then_the_flags(tmp_path):
    """Defaults <- --config <- flags, key by key: a flag wins over the file, the file over the
    defaults, and a flag left out (None) leaves the file's value."""
    from uavtl_cli.training.api import training_config

    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"seed": 3, "episodes": 40, "robust": {"q_lr": 2e-4}}))
    defaults = resolve_training({})
    cfg = training_config(str(f), {"seed": 5, "episodes": None, "algo": "dueling"})
    assert cfg["seed"] == 5 and cfg["algo"] == "dueling"  # the flags
    assert cfg["episodes"] == 40 and cfg["robust"]["q_lr"] == 2e-4  # the file
    # the rest of the file's section and everything else: the defaults
    assert cfg["robust"]["policy_lr"] == defaults["robust"]["policy_lr"]
    assert cfg["batch_size"] == defaults["batch_size"]
    assert training_config(None, {})["seed"] == defaults["seed"]
    with pytest.raises(BadInputError, match="command line"):
        training_config(str(f), {"episodes": 0})  # flags are validated too


@pytest.mark.slow
def test_train_flags_reach_the_stored_config_and_the_final_evaluation(tmp_path):
    """``--seed`` over the file's seed and ``--d-th`` over the scenario's budget (the d_th
    sweep of figure 4 relies on it) are what the run records and is evaluated with."""
    scen, _ = _scenario_file(tmp_path)
    small = tmp_path / "s.yaml"
    small.write_text(yaml.safe_dump({**SMALL, "episodes": 2, "seed": 3}))
    work = tmp_path / "w"
    args = ["train", "--scenario", str(scen), "--config", str(small), "--quiet"]
    res = uavtl(*args, "--seed", "5", "--d-th", "0", workdir=work)
    assert res.returncode == 0, res.stderr
    stored = yaml.safe_load((work / "runs" / "run1" / "config.yaml").read_text())
    assert stored["training"]["seed"] == 5 and stored["training"]["episodes"] == 2
    assert stored["scenario"]["mission"]["failure_budget"] == 0
    assert SCENARIO.get("mission", {}).get("failure_budget", 10) != 0  # the flag changed it
    row = json.loads((work / "runs" / "run1" / "final_eval.json").read_text())["rows"][0]
    assert row["d_th"] == 0
    # with no failure allowed, every episode with a failure is a violation: the share of
    # violations is positive exactly when failures are, and at least mean failures / N_max
    assert (row["violation_rate"] > 0) == (row["mean_failures"] > 0)
    assert row["violation_rate"] >= row["mean_failures"] / 40 - 1e-12


@pytest.mark.slow
def test_device_cuda_without_cuda_is_one_line_and_leaves_no_run(tmp_path, monkeypatch):
    """--device cuda on a machine without CUDA (as CI is) is refused before a run folder is
    made; auto falls back to the CPU there and picks CUDA where it exists."""
    from uavtl_cli.training.api import resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu" and resolve_device("cpu") == "cpu"
    with pytest.raises(BadInputError, match="no CUDA device is available"):
        resolve_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == "cuda" and resolve_device("cuda") == "cuda"
    monkeypatch.undo()
    if torch.cuda.is_available():
        return  # the CLI half needs a machine without CUDA
    scen, _ = _scenario_file(tmp_path)
    res = uavtl("train", "--scenario", str(scen), "--device", "cuda", workdir=tmp_path / "w")
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1
    assert lines[0] == "error: --device cuda: no CUDA device is available"
    assert not (tmp_path / "w" / "runs" / "run1").exists()


@pytest.mark.slow
def test_impossible_long_start_curriculum_refused_before_the_run_folder(tmp_path):
    """long_start_min_steps above the scenario's N_max (40) is refused in one line, and no run
    folder is left behind to block the corrected command."""
    scen, _ = _scenario_file(tmp_path)
    bad = tmp_path / "far.yaml"
    bad.write_text(yaml.safe_dump({**SMALL, "long_start_share": 0.5, "long_start_min_steps": 41}))
    work = tmp_path / "w"
    res = uavtl("train", "--scenario", str(scen), "--config", str(bad), "--quiet", workdir=work)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:")
    assert "more than N_max (40)" in lines[0]
    assert not (work / "runs" / "run1").exists()


@pytest.mark.slow
def test_existing_run_refused_and_damaged_checkpoint(tmp_path):
    scen, cfg = _scenario_file(tmp_path)
    small = tmp_path / "s.yaml"
    small.write_text(yaml.safe_dump({**SMALL, "episodes": 4}))
    base = ["train", "--scenario", str(scen), "--config", str(small), "--quiet"]
    assert uavtl(*base, workdir=tmp_path / "w").returncode == 0  # named run1
    assert (tmp_path / "w" / "runs" / "run1" / "final_eval.json").is_file()
    res = uavtl(*base, "--name", "run1", workdir=tmp_path / "w")
    assert res.returncode == 2 and "exists; use --resume" in res.stderr
    ck = tmp_path / "w" / "runs" / "run1" / "checkpoints" / "latest.pt"
    ck.write_bytes(ck.read_bytes()[: len(ck.read_bytes()) // 3])
    res = uavtl("train", "--name", "run1", "--resume", workdir=tmp_path / "w")
    assert res.returncode == 2 and "damaged or unreadable checkpoint" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    res = uavtl(*base, workdir=tmp_path / "w")  # the next free name
    assert res.returncode == 0 and (tmp_path / "w" / "runs" / "run2").is_dir()


_THREADS_SCRIPT = """
import pathlib, sys, torch
from tests.worlds import make_world
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir
2.0 ** torch.arange(6.0)  # torch's OpenMP runtime starts first, as loading a teacher starts it
cfg = resolve_training({"algo": "dueling", "dueling": {"hidden": [8, 8], "replay_size": 100}})
Trainer(RunDir(pathlib.Path(sys.argv[1])), cfg, make_world(), {"episodes": 5, "seed": 1})
print(torch.get_num_threads())
"""


@pytest.mark.slow
def test_trainer_runs_torch_on_its_configured_threads(tmp_path):
    """Numba's OpenMP layer shares the OpenMP runtime with torch: launched after torch's runtime
    has started (numba.set_num_threads launches it), it resets torch's thread count to all
    cores. A transfer (which builds the teacher's networks first) then ran torch on 2 threads,
    240 ms per update. The trainer must set torch's threads after Numba's. A fresh process,
    because the layer launches once per process."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one core: the thread counts cannot differ")
    out = subprocess.run(
        [sys.executable, "-c", _THREADS_SCRIPT, str(tmp_path / "run")],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parent.parent,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "1"


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"robust": {"replay_size": 10**9}}, "robust.replay_size"),
        ({"dueling": {"replay_size": 10**9}}, "dueling.replay_size"),
        ({"robust": {"q_hidden": [64, 10**9]}}, "robust.q_hidden[1]"),
        ({"robust": {"policy_hidden": [0]}}, "robust.policy_hidden[0]"),
        ({"dueling": {"hidden": [100_000, 100_000]}}, "dueling.hidden[0]"),
        ({"select_starts": 10**8}, "select_starts"),
        ({"eval_starts": 10**8}, "eval_starts"),
    ],
)
def test_sizes_that_no_machine_holds_are_refused(data, key):
    """A typo such as replay_size 10**9 ended in the kernel's OOM kill with no message."""
    with pytest.raises(BadInputError, match=rf"key '{re.escape(key)}'.*out of range"):
        resolve_training(data)
    resolve_training({"robust": {"replay_size": 10**7, "q_hidden": [16_384]}})  # the bounds
