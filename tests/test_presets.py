"""Learner presets (docs/training.md, "Learner presets"): the shipped files resolve, ``paper``
holds the paper's printed values and ``tuned`` the default, and ``--learner`` reaches a run's
stored config through train, transfer and reproduce, in the order preset, file, flags."""

from __future__ import annotations

import re
from importlib import resources

import pytest
import torch
import yaml

from tests.cli_helpers import assert_one_line_error, run_uavtl
from tests.test_training import SCENARIO, SMALL
from tests.worlds import make_world
from uavtl_cli.config.presets import load_preset, overlay, preset_names
from uavtl_cli.config.training import TRAIN_SCHEMA, resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.report.collect import flatten
from uavtl_cli.training.api import training_config
from uavtl_cli.training.loop import make_agent
from uavtl_cli.transfer.api import learner_config

# The keys where the paper prints a value other than uavtl's default, with that value. Listed
# here, not derived from the file, so that a change of a default (or of the preset) cannot
# silently change what "paper" means: a new default makes the comparison below fail.
PAPER_DIFFERS = {
    "position_octaves": 0,
    "long_start_share": 0.0,
    "robust.q_lr_end": None,
    "robust.policy_lr": 1e-6,
    "robust.policy_lr_end": None,
    "robust.q_hidden": [64, 64, 32],
    "robust.init": "paper",
    "robust.failure_cost": 0.0,
    "robust.constraint_discount": None,
    "robust.q_c_residual": False,
    "robust.twin_constraint": False,
    "robust.cost_trace_cut": None,
    "dueling.lr": 0.01,
    "dueling.loss": "mse",
}
# The keys the paper prints at uavtl's default value: the preset sets them too.
PAPER_SAME = {
    "n_step": 10,
    "discount": 0.99,
    "batch_size": 32,
    "priority_eta": 0.9,
    "train_every": 1,
    "robust.replay_size": 200_000,
    "robust.q_lr": 1e-4,
    "robust.policy_hidden": [512, 256, 128, 128, 64, 64, 32],
    "robust.policy_target_every": 5,
    "robust.q_target_every": 25,
    "dueling.replay_size": 100_000,
    "dueling.hidden": [512, 256, 128, 128],
    "dueling.param_noise_std": 0.0,  # the paper's 0.1 is at mmWave only (the file says why)
    "dueling.explore_temperature": 0.0,  # the paper has no Boltzmann draws
}


def _schema_keys(schema=TRAIN_SCHEMA, prefix: str = "") -> list[str]:
    keys = []
    for key, node in schema.items():
        keys += _schema_keys(node, f"{prefix}{key}.") if isinstance(node, dict) else [prefix + key]
    return keys


def test_every_shipped_preset_resolves_against_the_schema():
    assert set(preset_names()) >= {"paper", "tuned"}
    for name in preset_names():
        data = load_preset(name)
        assert isinstance(data, dict)
        assert set(flatten(data)) <= set(_schema_keys()), name
        resolve_training(data, name)


def test_paper_differs_from_the_default_exactly_where_the_paper_prints_otherwise():
    paper = flatten(resolve_training(load_preset("paper")))
    default = flatten(resolve_training({}))
    differs = {k for k in default if paper[k] != default[k]}
    assert differs == set(PAPER_DIFFERS)
    assert {k: paper[k] for k in PAPER_DIFFERS} == PAPER_DIFFERS
    # the file sets the printed keys and nothing else
    assert flatten(load_preset("paper")) == {**PAPER_DIFFERS, **PAPER_SAME}


def test_the_paper_preset_accounts_for_every_training_key():
    """Each key is set or named in a comment (the paper's place, or "not printed")."""
    text = resources.files("uavtl_cli.presets").joinpath("paper.yaml").read_text()
    missing = [k for k in _schema_keys() if not re.search(rf"\b{k.split('.')[-1]}\b", text)]
    assert not missing
    assert "not printed in the paper: uavtl's default" in text


def test_tuned_is_the_default():
    assert load_preset("tuned") == {}
    assert resolve_training(load_preset("tuned")) == resolve_training({})
    assert training_config(None, {}, "tuned") == training_config(None, {})


def test_an_agent_built_from_paper_has_the_papers_networks():
    cfg = resolve_training(overlay(load_preset("paper"), {"robust": {"init_steps": 0}}))
    agent = make_agent({**cfg, "algo": "robust"}, make_world(), "cpu")
    for net in (agent.q_c, agent.q_d):
        widths = [m.out_features for m in net.modules() if isinstance(m, torch.nn.Linear)]
        assert widths == [64, 64, 32, agent.n_actions]
    assert agent.network_names == ("q_c", "q_d", "policy") and not hasattr(agent, "q_d2")
    for net in (agent.q_c, agent.q_d, agent.policy):  # raw positions: no Fourier features
        assert net.encode.octaves == 0 and net.encode.out_dim == agent.obs_dim
    obs = torch.rand(5, agent.obs_dim, dtype=torch.float32)
    assert agent.cost_prior(obs) == 0.0  # Q_C the network alone
    assert agent.cost_trace_cut is None and agent.failure_cost == 0.0
    assert agent.constraint_discount() == cfg["discount"]
    assert agent.policy_opt.param_groups[0]["lr"] == 1e-6
    dueling = make_agent({**cfg, "algo": "dueling"}, make_world(), "cpu")
    assert dueling.opt.param_groups[0]["lr"] == 0.01


def test_resolution_order_is_preset_then_file_then_flags(tmp_path):
    own = tmp_path / "own.yaml"
    own.write_text(yaml.safe_dump({"episodes": 7, "robust": {"q_hidden": [8], "q_lr": 3e-4}}))
    cfg = training_config(str(own), {"seed": 4, "episodes": 9}, "paper")
    assert cfg["robust"]["policy_lr"] == 1e-6  # the preset's
    assert cfg["robust"]["q_hidden"] == [8] and cfg["robust"]["q_lr"] == 3e-4  # the file's
    assert cfg["episodes"] == 9 and cfg["seed"] == 4  # the flags'
    with pytest.raises(BadInputError, match=r"^unknown learner preset 'nope' \(known: paper, "):
        training_config(None, {}, "nope")


def test_a_transfer_learner_takes_the_preset_over_its_teachers_config():
    """Non-architecture keys apply over the teacher's; a key that would change its networks is
    refused naming the key, so a paper learner needs a paper teacher."""
    paper = load_preset("paper")
    teacher = resolve_training({**paper, "algo": "dueling"})
    learner = learner_config(teacher, {}, True, config_data=paper, config_source="p")
    assert learner["dueling"]["lr"] == 0.01  # the paper's rate, not the fine-tune fifth
    assert learner["dueling"]["explore_temperature"] == 0.0
    default_teacher = resolve_training({"algo": "robust"})
    with pytest.raises(BadInputError, match="^learner preset paper: key 'position_octaves'"):
        learner_config(
            default_teacher, {}, True, config_data=paper, config_source="learner preset paper"
        )
    robust_teacher = resolve_training({**paper, "algo": "robust"})
    with_policy_rate = overlay(paper, {"robust": {"policy_lr": 1e-5}})
    learner = learner_config(robust_teacher, {}, True, config_data=with_policy_rate)
    assert learner["robust"]["policy_lr"] == 1e-5 and learner["robust"]["init"] == "paper"


def test_reproduce_applies_the_preset_to_every_run_of_the_grid():
    from tests.test_reproduce import SCENARIOS, TINY
    from uavtl_cli.reproduce.graph import build_graph
    from uavtl_cli.reproduce.profiles import with_learner

    keys = overlay(load_preset("paper"), {"episodes": 999, "robust": {"init_steps": 3}})
    jobs = build_graph(with_learner(TINY, "paper", keys), scenarios=SCENARIOS)
    runs = [j for j in jobs if j.kind in ("train", "transfer")]
    assert runs and all(j.config["learner"] == "paper" for j in runs)
    for job in runs:
        training = job.config["training"]
        assert training["episodes"] == TINY.episodes  # each job keeps its own length
        assert training["robust"]["policy_lr"] == 1e-6 and training["robust"]["q_hidden"] == [
            64,
            64,
            32,
        ]
    duel_tl = next(j for j in runs if j.name == "tiny-dueling-tl-s0")
    assert duel_tl.config["training"]["dueling"]["lr"] == 0.01
    plain_jobs = build_graph(TINY, scenarios=SCENARIOS)  # no preset: configs as before
    assert all("learner" not in j.config for j in plain_jobs)


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """A 2-episode run made with ``--learner paper`` and a file over it, through the CLI."""
    root = tmp_path_factory.mktemp("presets")
    scen = root / "tiny.yaml"
    scen.write_text(yaml.safe_dump(SCENARIO))
    small = root / "small.yaml"
    small.write_text(yaml.safe_dump(SMALL))
    work = root / "w"
    args = ("--scenario", str(scen), "--learner", "paper", "--config", str(small))
    res = run_uavtl("train", *args, "--episodes", "2", "--quiet", workdir=work)
    assert res.returncode == 0, res.stderr
    return work, args


@pytest.mark.slow
def test_learner_reaches_the_stored_config(paper_run):
    work, _ = paper_run
    stored = yaml.safe_load((work / "runs" / "run1" / "config.yaml").read_text())
    assert stored["learner"] == "paper"
    assert list(stored)[:4] == ["format_version", "env", "band", "learner"]
    training = stored["training"]
    assert training["robust"]["policy_lr"] == 1e-6 and training["robust"]["init"] == "paper"
    assert training["robust"]["q_hidden"] == SMALL["robust"]["q_hidden"]  # the file's
    assert training["episodes"] == 2  # the flag's


@pytest.mark.slow
def test_resume_accepts_the_stored_learner_and_refuses_another(paper_run):
    work, args = paper_run
    res = run_uavtl("train", "--name", "run1", "--resume", "--learner", "tuned", workdir=work)
    assert_one_line_error(res, 2, "--learner (stored 'paper', given 'tuned')")


@pytest.mark.slow
def test_a_transfer_preset_that_changes_the_teachers_networks_is_refused(paper_run):
    work, _ = paper_run  # the teacher's Q widths are the file's, not the paper's
    res = run_uavtl("transfer", "--teacher", "run1", "--learner", "paper", workdir=work)
    assert_one_line_error(res, 2, "learner preset paper: key 'robust.q_hidden'", "architecture")


@pytest.mark.parametrize(
    "command", [("train",), pytest.param(("reproduce", "--dry-run"), marks=pytest.mark.slow)]
)
def test_an_unknown_preset_is_a_one_line_error_naming_the_known_ones(tmp_path, command):
    res = run_uavtl(*command, "--learner", "nope", workdir=tmp_path / "w")
    assert_one_line_error(res, 2, "unknown learner preset 'nope'", "paper, tuned")
