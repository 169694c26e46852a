"""The robust agent's optional switches read from old and new configs."""

from __future__ import annotations

from dataclasses import fields

from uavtl_cli.agents.robust_switches import RobustSwitches
from uavtl_cli.config.training import resolve_training


def test_a_config_without_the_keys_reads_as_the_code_before_them():
    """A run folder's config.yaml of before a switch existed: every switch off (one Q_D, no
    bonuses or terminal cost, uncut targets, acting ahead, linear schedules)."""
    old = RobustSwitches.of({"q_lr": 1e-4})  # a robust section of before the switches
    assert old == RobustSwitches()
    assert old.twin_constraint is False and old.cost_trace_cut is None and old.act_ahead


def test_a_resolved_config_carries_every_switch_through_with_its_type():
    robust = {"twin_constraint": True, "failure_cost": 3, "model_steps": 2.0}
    robust |= {"cost_trace_cut": 0.5, "explore_temperature": 4, "lr_schedule": "cosine"}
    cfg = resolve_training({"algo": "robust", "robust": robust})
    switches = RobustSwitches.of(cfg["robust"])
    for field in fields(RobustSwitches):
        assert field.name in cfg["robust"], field.name  # every switch is a config key
        assert getattr(switches, field.name) == cfg["robust"][field.name]
    assert switches.twin_constraint is True and switches.lr_schedule == "cosine"
    assert isinstance(switches.failure_cost, float) and switches.failure_cost == 3.0
    assert isinstance(switches.model_steps, int) and switches.model_steps == 2
    assert switches.cost_trace_cut == 0.5
