"""Transfer by teacher advice (docs/model.md, section 10): weight noise, the advice gate, ablation
switches, exact resume, the CLI checks, and a small-map transfer that must beat learning from
scratch."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from tests.cli_helpers import run_uavtl
from tests.worlds import TINY_SCENARIO, make_world
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.loop import Trainer, make_agent
from uavtl_cli.training.runs import RunDir
from uavtl_cli.transfer.advice import AdvisedTrainer, teacher_states
from uavtl_cli.transfer.api import learner_config
from uavtl_cli.transfer.defaults import (
    DEFAULT_TRANSFER,
    ROBUST_POLICY_TEMPERATURE,
    resolve_policy_temperature,
)
from uavtl_cli.transfer.weights import transfer_weights

SMALL = {
    "episodes": 12,
    "checkpoint_every": 4,
    "eval_every": 4,
    "eval_starts": 10,
    "final_eval_episodes": 20,
    "learning_starts": 40,
    "n_step": 3,
    "batch_size": 16,
    "robust": {"q_hidden": [16, 16], "policy_hidden": [32, 16], "init_steps": 20},
    "dueling": {"hidden": [32, 16]},
}
EVAL = {"episodes": 40, "seed": 1}


def two_band_world():
    """A 200 m city whose 'sub6' band fails in one block and whose 'mmwave' band fails in a
    larger block in the same place: the teacher's detour still helps at mmWave."""
    sub6 = np.zeros((20, 20), np.uint8)
    sub6[5:15, 5:15] = 1
    mmw = np.zeros((20, 20), np.uint8)
    mmw[4:16, 4:16] = 1
    kw = {"n": 20, "goal": (175.0, 175.0), "half": 15.0, "max_steps": 60, "budget": 2}
    return make_world(failure=sub6, **kw), make_world(failure=mmw, **kw)


def _agent(algo: str, world, **over):
    return make_agent(resolve_training({**SMALL, "algo": algo, **over}), world, "cpu")


@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_weight_noise_has_the_requested_std(algo):
    world, _ = two_band_world()
    teacher, learner = _agent(algo, world), _agent(algo, world, seed=5)
    transfer_weights(teacher, learner, 0.1, torch.Generator().manual_seed(0))
    diffs = []
    for name in learner.network_names:
        src, dst = getattr(teacher, name), getattr(learner, name)
        diffs += [
            (b - a).flatten() for a, b in zip(src.parameters(), dst.parameters(), strict=True)
        ]
        target = getattr(learner, f"{name}_target")
        for a, b in zip(dst.parameters(), target.parameters(), strict=True):
            assert torch.equal(a, b)  # targets restart from the noisy online network
    d = torch.cat(diffs)
    assert d.numel() > 1000
    assert abs(d.std().item() - 0.1) < 0.01 and abs(d.mean().item()) < 0.01
    transfer_weights(teacher, learner, 0.0, torch.Generator().manual_seed(0))
    for name in learner.network_names:
        for a, b in zip(
            getattr(teacher, name).parameters(), getattr(learner, name).parameters(), strict=True
        ):
            assert torch.equal(a, b)


def test_policy_temperature_softens_the_policy_and_keeps_its_argmax():
    world, _ = two_band_world()
    teacher, learner = _agent("robust", world), _agent("robust", world, seed=5)
    with torch.no_grad():  # a sharp teacher, as after training
        out = [m for m in teacher.policy.modules() if isinstance(m, torch.nn.Linear)][-1]
        out.weight.mul_(30.0)
        out.bias.mul_(30.0)
    transfer_weights(teacher, learner, 0.0, torch.Generator().manual_seed(0), 8.0)
    obs = torch.rand(500, teacher.obs_dim)
    with torch.no_grad():
        t_logits, l_logits = teacher.policy(obs), learner.policy(obs)
        l_target = learner.policy_target(obs)
    torch.testing.assert_close(l_logits, t_logits / 8.0, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(l_target, l_logits)  # the baseline pi_B starts softened too
    assert torch.equal(l_logits.argmax(1), t_logits.argmax(1))  # the greedy policy is kept

    def entropy(logits):
        return -(torch.softmax(logits, 1) * torch.log_softmax(logits, 1)).sum(1).mean()

    assert entropy(l_logits) > entropy(t_logits) + 0.2
    for name in ("q_c", "q_d"):  # only the policy is softened
        for a, b in zip(
            getattr(teacher, name).parameters(), getattr(learner, name).parameters(), strict=True
        ):
            assert torch.equal(a, b)
    duel_t, duel_l = _agent("dueling", world), _agent("dueling", world, seed=5)
    with pytest.raises(BadInputError, match="policy network"):
        transfer_weights(duel_t, duel_l, 0.0, torch.Generator().manual_seed(0), 8.0)


def test_policy_temperature_defaults_per_learner():
    assert resolve_policy_temperature(None, "robust", True) == ROBUST_POLICY_TEMPERATURE > 1
    assert resolve_policy_temperature(None, "dueling", True) == 1.0  # no policy to soften
    assert resolve_policy_temperature(None, "robust", False) == 1.0  # nothing transferred
    assert resolve_policy_temperature(1.0, "dueling", True) == 1.0
    assert resolve_policy_temperature(3.0, "robust", True) == 3.0
    for value, algo, weights in (
        (3.0, "dueling", True),
        (3.0, "robust", False),
        (0.0, "robust", True),
    ):
        with pytest.raises(BadInputError):
            resolve_policy_temperature(value, algo, weights)


def test_weight_transfer_refuses_other_architectures():
    world, _ = two_band_world()
    with pytest.raises(BadInputError, match="architecture"):
        transfer_weights(
            _agent("dueling", world),
            _agent("dueling", world, dueling={"hidden": [8, 8]}),
            0.1,
            torch.Generator(),
        )
    with pytest.raises(BadInputError, match="teacher is robust"):
        transfer_weights(_agent("robust", world), _agent("dueling", world), 0.1, torch.Generator())


class SpyTrainer(AdvisedTrainer):
    """Records, for every step, whether the state was known before it and who acted."""

    def choose_action(self, obs, step):
        pos = obs.astype(np.float64) * self.world.area_m
        known = bool(self.memory.known_mask(pos[None])[0])
        size = len(self.memory)
        action, by_teacher = super().choose_action(obs, step)
        if by_teacher:
            teacher_action = int(self.teacher.act(obs[None])[0])
            self.log.append((known, by_teacher, action == teacher_action, len(self.memory) - size))
        else:
            self.log.append((known, by_teacher, True, len(self.memory) - size))
        return action, by_teacher


def _advised(tmp_path: Path, algo: str, teacher, topts: dict, cls=AdvisedTrainer, **over):
    sub6, mmw = two_band_world()
    tcfg = learner_config(
        resolve_training({**SMALL, "algo": algo, **over}), {}, topts.get("weights", True)
    )
    trainer = cls(
        RunDir(tmp_path), tcfg, mmw, EVAL, teacher=teacher, teacher_world=sub6, topts=topts
    )
    trainer.log = []
    return trainer


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_teacher_acts_exactly_in_unknown_states(tmp_path, algo):
    sub6, _ = two_band_world()
    teacher = _agent(algo, sub6, seed=3)
    # Few prefill episodes, so that part of the small map stays unknown.
    topts = {"theta_m": 20.0, "prefill_episodes": 4}
    trainer = _advised(tmp_path, algo, teacher, topts, cls=SpyTrainer)
    prefill = teacher_states(teacher, sub6, 4, 0)
    assert len(trainer.memory) == len(prefill) == trainer.prefilled > 4  # every visited state
    trainer.train(stop_after=6)
    log = trainer.log
    assert any(by for _, by, _, _ in log) and any(not by for _, by, _, _ in log)
    for known, by_teacher, teacher_choice, added in log:
        assert by_teacher == (not known)
        assert teacher_choice  # the teacher's own greedy action
        assert added == (1 if by_teacher else 0)  # an unknown state joins C
    with RunDir(tmp_path).episodes_csv.open() as f:
        rows = list(csv.DictReader(f))
    shares = [float(r["teacher_share"]) for r in rows]
    assert len(rows) == 6 and all(0.0 <= s <= 1.0 for s in shares) and max(shares) > 0


def test_ablation_switches(tmp_path):
    sub6, _ = two_band_world()
    teacher = _agent("dueling", sub6, seed=3)
    no_advice = _advised(tmp_path / "a", "dueling", teacher, {"advice": False})
    assert len(no_advice.memory) == 0
    no_advice.train(stop_after=3)
    with no_advice.run.episodes_csv.open() as f:
        assert all(float(r["teacher_share"]) == 0.0 for r in csv.DictReader(f))
    no_prefill = _advised(tmp_path / "b", "dueling", teacher, {"prefill": False}, cls=SpyTrainer)
    assert len(no_prefill.memory) == 0
    no_prefill.train(stop_after=1)
    assert no_prefill.log[0][:2] == (False, True)  # nothing is known: the teacher takes step 0
    no_weights = _advised(tmp_path / "c", "dueling", teacher, {"weights": False})
    a = torch.cat([p.flatten() for p in teacher.q.parameters()])
    b = torch.cat([p.flatten() for p in no_weights.agent.q.parameters()])
    assert (a - b).abs().mean() > 0.01  # not the teacher's weights
    assert no_weights.agent.epsilon() == 1.0  # and the scratch exploration schedule
    with_weights = _advised(tmp_path / "d", "dueling", teacher, {})
    assert with_weights.agent.epsilon() == pytest.approx(SMALL.get("epsilon_end", 0.05))


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_advice_stops_after_advice_episodes(tmp_path, algo):
    """With advice_episodes = 2 the first two episodes are those of the advised run, to the
    digit, and from episode 2 on the teacher never acts, even where the state is unknown."""
    sub6, _ = two_band_world()
    teacher = _agent(algo, sub6, seed=3)
    rows = {}
    for until in (None, 2):
        topts = {"prefill": False, "advice_episodes": until}  # step 0 is always unknown
        trainer = _advised(tmp_path / str(until), algo, teacher, topts, cls=SpyTrainer)
        trainer.train(stop_after=5)
        with trainer.run.episodes_csv.open() as f:
            rows[until] = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]
        log = trainer.log
    limited, advised = rows[2], rows[None]
    assert limited[:2] == advised[:2]
    assert float(limited[0]["teacher_share"]) > 0  # the teacher took at least step 0
    assert all(float(r["teacher_share"]) == 0.0 for r in limited[2:])
    assert any(float(r["teacher_share"]) > 0 for r in advised[2:])  # it would have acted
    steps_first_two = sum(int(r["steps"]) for r in limited[:2])
    after = log[steps_first_two:]
    assert any(not known for known, _, _, _ in after)  # unknown states, and yet
    assert not any(by for _, by, _, _ in after)  # the learner acted in every one
    assert all(added == 0 for _, _, _, added in after)  # and the memory no longer grows


@pytest.mark.parametrize("until", [0, -3, 2.5, True, "200"])
def test_run_transfer_refuses_a_bad_advice_episodes(tmp_path, until):
    """The library API checks what the CLI's IntRange(min=1) checks, before touching a run."""
    from uavtl_cli.transfer.api import run_transfer

    tcfg = learner_config(resolve_training({**SMALL, "algo": "dueling"}), {}, True)
    with pytest.raises(BadInputError, match="advice_episodes"):
        run_transfer(
            RunDir(tmp_path / "tl"), RunDir(tmp_path / "t"), tcfg, {"advice_episodes": until}
        )
    assert not (tmp_path / "tl").exists()


def test_learner_only_stores_its_own_decisions(tmp_path):
    sub6, _ = two_band_world()
    teacher = _agent("dueling", sub6, seed=3)
    counts = {}
    for only in (False, True):
        # few prefill episodes, so that the teacher surely acts in some states
        topts = {"teacher_transitions": not only, "prefill_episodes": 4}
        trainer = _advised(tmp_path / str(only), "dueling", teacher, topts)
        trainer.train(stop_after=3)
        with trainer.run.episodes_csv.open() as f:
            rows = list(csv.DictReader(f))
        steps = sum(int(r["steps"]) for r in rows)
        teacher_steps = round(sum(float(r["teacher_share"]) * int(r["steps"]) for r in rows))
        counts[only] = (trainer.agent.replay.size, steps, teacher_steps)
    size, steps, _ = counts[False]
    assert size == steps  # every transition enters the replay
    size, steps, teacher_steps = counts[True]
    assert 0 < teacher_steps < steps
    assert size == steps - teacher_steps  # only the learner's own decisions


def _weights(agent) -> list[torch.Tensor]:
    return [p.detach().clone() for n in agent.network_names for p in getattr(agent, n).parameters()]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_resumed_transfer_matches_uninterrupted(tmp_path, algo):
    sub6, _ = two_band_world()
    teacher = _agent(algo, sub6, seed=3)
    full = _advised(tmp_path / "full", algo, teacher, {})
    full.train()
    cut = _advised(tmp_path / "cut", algo, teacher, {})
    cut.train(stop_after=6)  # the checkpoint is at episode 4: episodes 5-6 are replayed
    resumed = _advised(tmp_path / "cut", algo, teacher, {})
    resumed.train()
    for a, b in zip(_weights(full.agent), _weights(resumed.agent), strict=True):
        assert torch.equal(a, b)
    assert full.memory.state_dict().keys() == resumed.memory.state_dict().keys()
    for k, v in full.memory.state_dict().items():
        assert np.array_equal(np.asarray(v), np.asarray(resumed.memory.state_dict()[k]))
    for name in ("episodes_csv", "evals_csv"):
        a = getattr(full.run, name).read_text().splitlines()
        b = getattr(resumed.run, name).read_text().splitlines()
        drop_wall = [line.rsplit(",", 1)[0] for line in a], [line.rsplit(",", 1)[0] for line in b]
        assert drop_wall[0] == drop_wall[1]


TEACHER_CFG = {
    **SMALL,
    "episodes": 150,
    "eval_every": 50,
    "eval_starts": 40,
    "final_eval_episodes": 100,
    "learning_starts": 200,
    "checkpoint_every": 150,
    "n_step": 5,
    "batch_size": 32,
    "dueling": {"epsilon_fraction": 0.5, "lr": 1e-3, "hidden": [64, 64]},
}


@pytest.mark.slow
def test_transfer_beats_scratch_at_the_first_evaluation(tmp_path):
    """A dueling teacher trained at 'sub6' on the block map; at 'mmwave' the transferred
    learner's first periodic evaluation beats the scratch learner's."""
    sub6, mmw = two_band_world()
    tcfg = resolve_training({**TEACHER_CFG, "algo": "dueling"})
    teacher = Trainer(RunDir(tmp_path / "teacher"), tcfg, sub6, EVAL)
    teacher.train()
    learner_cfg = learner_config({**tcfg, "episodes": 1}, {}, True)
    tl = AdvisedTrainer(
        RunDir(tmp_path / "tl"),
        learner_cfg,
        mmw,
        EVAL,
        teacher=teacher.agent,
        teacher_world=sub6,
        topts={},
    )
    scratch = Trainer(RunDir(tmp_path / "scratch"), {**tcfg, "episodes": 1}, mmw, EVAL)
    first_tl, first_scratch = tl.periodic_eval(0), scratch.periodic_eval(0)
    assert first_tl["success_rate"] >= first_scratch["success_rate"] + 0.3


# -- the CLI --------------------------------------------------------------------------------
SCENARIO = TINY_SCENARIO


@pytest.fixture(scope="module")
def teacher_workdir(tmp_path_factory):
    root = tmp_path_factory.mktemp("tl")
    (root / "tiny.yaml").write_text(yaml.safe_dump(SCENARIO))
    (root / "other.yaml").write_text(yaml.safe_dump({**SCENARIO, "name": "other", "seed": 9}))
    (root / "small.yaml").write_text(yaml.safe_dump({**SMALL, "episodes": 6}))
    work = root / "w"
    base = ["train", "--scenario", str(root / "tiny.yaml"), "--config", str(root / "small.yaml")]
    for algo, band in (("robust", "sub6"), ("dueling", "sub6"), ("dueling", "mmwave")):
        r = run_uavtl(*base, "--algo", algo, "--band", band, "--quiet", "--name",
                      f"{algo}-{band}", workdir=work)  # fmt: skip
        assert r.returncode == 0, r.stderr
    return root, work


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_transfer_command_writes_a_run(teacher_workdir, algo):
    root, work = teacher_workdir
    name = f"tl-{algo}"
    r = run_uavtl("transfer", "--teacher", f"{algo}-sub6", "--episodes", "5", "--name", name,
                  "--prefill-episodes", "20", "--quiet", workdir=work)  # fmt: skip
    assert r.returncode == 0, r.stderr
    run = work / "runs" / name
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["band"] == "mmwave" and config["training"]["algo"] == algo
    t = config["transfer"]
    assert t["teacher"] == f"{algo}-sub6" and t["teacher_algo"] == algo
    assert (
        t["noise_std"] == DEFAULT_TRANSFER["noise_std"]
        and t["theta_m"] == 20.0
        and t["prefill_episodes"] == 20
    )
    assert t["weights"] and t["advice"] and t["prefill"]
    # the resolved temperature is recorded: a robust learner's policy starts softened
    assert t["policy_temperature"] == (ROBUST_POLICY_TEMPERATURE if algo == "robust" else 1.0)
    assert (run / "final_eval.json").is_file()
    with (run / "metrics" / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["episode"]) for r in rows] == list(range(5))
    # resuming a finished run is a no-op that keeps the logs
    before = (run / "metrics" / "episodes.csv").read_text()
    r = run_uavtl("transfer", "--name", name, "--resume", "--quiet", workdir=work)
    assert r.returncode == 0, r.stderr
    assert (run / "metrics" / "episodes.csv").read_text() == before
    # the original command with --resume is accepted (its flags equal the stored config) ...
    original = ["--teacher", f"{algo}-sub6", "--episodes", "5", "--prefill-episodes", "20"]
    r = run_uavtl("transfer", "--name", name, "--resume", "--quiet", *original, workdir=work)
    assert r.returncode == 0, r.stderr
    # ... and options that a resume would ignore are refused, not dropped silently, each named
    # with its stored and given value
    other = "dueling-sub6" if algo == "robust" else "robust-sub6"
    for extra, stored in (
        (["--episodes", "10"], "5"),
        (["--teacher", other], f"'{algo}-sub6'"),
        (["--no-advice"], "False"),
    ):
        r = run_uavtl("transfer", "--name", name, "--resume", *extra, workdir=work)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert f"{extra[0]} (stored {stored}, given " in lines[0], r.stderr
    assert (run / "metrics" / "episodes.csv").read_text() == before


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("--teacher", "nope"), "no run 'nope'"),
        (("--teacher", "dueling-mmwave"), "a teacher must be a sub6 run"),
        (("--teacher", "a/b"), "run name"),
        ((), "--teacher RUN is required"),
        (("--teacher", "dueling-sub6", "--scenario", "OTHER"), "--allow-city-mismatch"),
        (("--name", "robust-sub6", "--resume"), "not a transfer run"),
        (("--teacher", "dueling-sub6", "--policy-temperature", "8"), "robust teacher"),
        (("--teacher", "robust-sub6", "--policy-temperature", "8", "--no-weights"), "weight"),
        (("--teacher", "robust-sub6", "--policy-temperature", "0"), "policy-temperature"),
        (("--teacher", "robust-sub6", "--no-advice", "--advice-episodes", "5"), "--no-advice"),
    ],
)
def test_transfer_bad_input(teacher_workdir, args, fragment):
    root, work = teacher_workdir
    args = tuple(str(root / "other.yaml") if a == "OTHER" else a for a in args)
    r = run_uavtl("transfer", *args, "--episodes", "2", "--quiet", workdir=work)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0], r.stderr
    if "nope" in args:
        assert "robust-sub6" in lines[0]  # a missing teacher lists the runs that exist


@pytest.mark.slow
def test_city_mismatch_allowed_with_the_flag(teacher_workdir):
    root, work = teacher_workdir
    r = run_uavtl("transfer", "--teacher", "dueling-sub6", "--scenario", str(root / "other.yaml"),
                  "--allow-city-mismatch", "--episodes", "2", "--name", "tl-other",
                  "--prefill-episodes", "5", "--quiet", workdir=work)  # fmt: skip
    assert r.returncode == 0, r.stderr
    config = yaml.safe_load((work / "runs" / "tl-other" / "config.yaml").read_text())
    assert config["env"] == "other" and config["transfer"]["teacher_env"] == "tiny"


@pytest.mark.slow
def test_transfer_command_reads_a_learner_config(teacher_workdir, tmp_path):
    _, work = teacher_workdir
    cfg = tmp_path / "ft.yaml"
    cfg.write_text("dueling: {lr: 2.0e-5}\n")
    args = ("--teacher", "dueling-sub6", "--config", str(cfg), "--episodes", "2", "--quiet")
    r = run_uavtl("transfer", *args, "--name", "tl-ft", "--prefill-episodes", "5", workdir=work)
    assert r.returncode == 0, r.stderr
    config = yaml.safe_load((work / "runs" / "tl-ft" / "config.yaml").read_text())
    assert config["training"]["dueling"]["lr"] == 2.0e-5
    cfg.write_text("dueling: [1, 2]\n")
    r = run_uavtl("transfer", *args, "--name", "tl-ft2", workdir=work)
    lines = r.stderr.strip().splitlines()
    assert r.returncode != 0 and len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert not (work / "runs" / "tl-ft2").exists()  # refused before a run folder was made


@pytest.mark.slow
def test_resume_refuses_a_teacher_replaced_since_the_transfer_started(teacher_workdir, tmp_path):
    """``train --force --name TEACHER`` with other settings, then ``transfer --resume``: the
    learner went on with advice from the new teacher without a word."""
    import shutil

    _, work = teacher_workdir
    mine = tmp_path / "w"
    shutil.copytree(work, mine)
    r = run_uavtl("transfer", "--teacher", "robust-sub6", "--episodes", "3", "--name", "tl",
                  "--prefill-episodes", "5", "--quiet", workdir=mine)  # fmt: skip
    assert r.returncode == 0, r.stderr
    stored = yaml.safe_load((mine / "runs" / "tl" / "config.yaml").read_text())["transfer"]
    assert len(stored["teacher_config_sha256"]) == 64
    assert run_uavtl("transfer", "--name", "tl", "--resume", workdir=mine).returncode == 0
    teacher = mine / "runs" / "robust-sub6" / "config.yaml"
    config = yaml.safe_load(teacher.read_text())
    config["training"]["seed"] += 5  # what a replacement with --seed 5 leaves
    teacher.write_text(yaml.safe_dump(config, sort_keys=False))
    r = run_uavtl("transfer", "--name", "tl", "--resume", workdir=mine)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "not the run this transfer started from" in lines[0]
