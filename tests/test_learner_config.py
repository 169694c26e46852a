"""The learner's config (docs/model.md, section 10): what a transfer learner takes from its
teacher's run config, what it changes (epsilon start, the dueling fine-tune rate and exploration),
and what a --config file may override (training keys, never the architecture)."""

from __future__ import annotations

import copy

import pytest

from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.transfer.api import learner_config


def test_learner_epsilon_schedule():
    """With weights the dueling learner starts at the teacher's final epsilon unless
    --learner-epsilon says otherwise; without weights it keeps the teacher's whole schedule."""
    teacher = resolve_training({"algo": "dueling"})
    start, end = teacher["dueling"]["epsilon_start"], teacher["dueling"]["epsilon_end"]
    assert start != end
    assert learner_config(teacher, {}, True)["dueling"]["epsilon_start"] == end
    assert learner_config(teacher, {}, True, epsilon_start=0.3)["dueling"]["epsilon_start"] == 0.3
    assert learner_config(teacher, {}, False)["dueling"]["epsilon_start"] == start
    assert teacher["dueling"]["epsilon_start"] == start  # the teacher's config is not modified


def test_dueling_learner_fine_tunes_at_a_fifth_of_the_teachers_rate():
    """With weights, the dueling learner's rate is the teacher's times the fine-tune scale; a
    --config rate wins; without weights (from scratch) and for robust rates nothing changes."""
    from uavtl_cli.transfer.defaults import DUELING_FINETUNE_LR_SCALE

    teacher = resolve_training({"algo": "dueling", "dueling": {"lr": 3e-4}})
    assert DUELING_FINETUNE_LR_SCALE == 0.2
    assert learner_config(teacher, {}, True)["dueling"]["lr"] == pytest.approx(6e-5)
    assert learner_config(teacher, {}, False)["dueling"]["lr"] == 3e-4
    given = learner_config(teacher, {}, True, config_data={"dueling": {"lr": 2e-5}})
    assert given["dueling"]["lr"] == 2e-5
    assert teacher["dueling"]["lr"] == 3e-4  # the teacher's config is not modified
    robust = resolve_training({"algo": "robust"})
    learner = learner_config(robust, {}, True)
    assert learner["robust"]["q_lr"] == robust["robust"]["q_lr"]
    assert learner["robust"]["policy_lr"] == robust["robust"]["policy_lr"]


def test_robust_learner_keeps_its_teachers_trace_cut_unless_its_config_sets_one():
    """The cut is a training option, not architecture: a learner inherits its teacher's value
    (an older teacher's config without the key means no cut: ``migrate`` fills in null), and a
    --config value wins, so an uncut teacher's learner can be given the current default."""
    from uavtl_cli.config.migrate import migrate

    robust = resolve_training({"algo": "robust"})
    assert robust["robust"]["cost_trace_cut"] == 0.5  # the default since 2026-12-23
    assert learner_config(robust, {}, True)["robust"]["cost_trace_cut"] == 0.5
    old = copy.deepcopy(robust)
    del old["robust"]["cost_trace_cut"]
    old = migrate({"scenario": {}, "training": old, "band": "sub6"})["training"]
    assert learner_config(old, {}, True)["robust"]["cost_trace_cut"] is None
    given = learner_config(old, {}, True, config_data={"robust": {"cost_trace_cut": 0.25}})
    assert given["robust"]["cost_trace_cut"] == 0.25
    assert old["robust"]["cost_trace_cut"] is None  # the teacher's config is not modified


def test_dueling_learner_explores_by_boltzmann_draws_unless_its_config_says_otherwise():
    """With weights the dueling learner's exploration temperature is the default (the teacher
    explored by epsilon alone); a --config value wins, 0 included (epsilon-greedy as before);
    without weights the learner explores like a scratch run."""
    from uavtl_cli.transfer.defaults import DUELING_EXPLORE_TEMPERATURE

    teacher = resolve_training({"algo": "dueling"})
    assert teacher["dueling"]["explore_temperature"] == 0.0
    assert DUELING_EXPLORE_TEMPERATURE == 1.0
    assert learner_config(teacher, {}, True)["dueling"]["explore_temperature"] == 1.0
    for given in (0.0, 0.5):
        cfg = {"dueling": {"explore_temperature": given}}
        learner = learner_config(teacher, {}, True, config_data=cfg)
        assert learner["dueling"]["explore_temperature"] == given
        assert learner["dueling"]["lr"] == pytest.approx(teacher["dueling"]["lr"] * 0.2)
    assert learner_config(teacher, {}, False)["dueling"]["explore_temperature"] == 0.0
    assert teacher["dueling"]["explore_temperature"] == 0.0  # the teacher's config is intact


def test_learner_config_file_overrides_training_keys_but_not_the_architecture():
    teacher = resolve_training({"algo": "dueling"})
    tcfg = learner_config(
        teacher, {}, True, config_data={"dueling": {"lr": 1e-5}, "batch_size": 16}
    )
    assert tcfg["dueling"]["lr"] == 1e-5 and tcfg["batch_size"] == 16
    assert teacher["dueling"]["lr"] != 1e-5  # the teacher's config is not modified
    with pytest.raises(BadInputError, match="dueling.hidden.*same"):
        learner_config(teacher, {}, True, config_data={"dueling": {"hidden": [8, 8]}})
    with pytest.raises(BadInputError, match="unknown key 'dueling.lrr'"):
        learner_config(teacher, {}, True, config_data={"dueling": {"lrr": 1e-5}})
    with pytest.raises(BadInputError, match="twin_constraint"):
        learner_config(teacher, {}, True, config_data={"robust": {"twin_constraint": False}})
