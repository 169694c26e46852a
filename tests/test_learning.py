"""Learning on a small map: both agents end well above the random policy and beat the straight
path; the robust agent should respect the failure budget that the straight (greedy) path
breaks."""

from __future__ import annotations

import numpy as np
import pytest

from tests.worlds import make_world
from uavtl_cli.config.training import resolve_training
from uavtl_cli.evaluation.evaluate import evaluate
from uavtl_cli.policies import make_yardstick
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir


def block_world():
    """200 m x 200 m, goal in the top-right corner, an outage block across the diagonal."""
    failure = np.zeros((20, 20), np.uint8)
    failure[5:15, 5:15] = 1
    return make_world(failure=failure, n=20, goal=(175.0, 175.0), half=15.0, max_steps=60, budget=2)


CONFIG = {
    # 150 episodes sat where the robust agent's learning took hold with this config: on an AVX2
    # host it ended at 0.44 / 0.47 / 0.81 success for seeds 0 / 1 / 2 (random 0.08), at 200 at
    # 0.79-0.82; with ROBUST_CONFIG below it ends at 0.945-1.0 after 200 (seeds 0-4)
    "episodes": 200,
    "eval_every": 50,
    "eval_starts": 40,
    "final_eval_episodes": 200,
    "learning_starts": 200,
    "checkpoint_every": 150,
    "n_step": 5,
    "robust": {"q_lr": 3e-4, "policy_lr": 1e-5},
    "dueling": {"epsilon_fraction": 0.5, "lr": 1e-3},
}

# The robust agent on this map is safe policy iteration from an infeasible start: the
# distance-seeking policy flies into the block from both strips beside it, and pi* improves
# one cell per evaluation of Q_D, from the strips' far edges inward (docs/experiments/small-map.md).
# So Q_D must evaluate pi* itself, and quickly: one-step targets (an n-step sum adds the behaviour's
# own continuation into the block), target copies every 2 episodes instead of 25 and a faster Q
# rate; the policy rate is the project's default. With the shared CONFIG (n = 5, copies every 25
# episodes) the agent learnt one strip only and broke the budget in 17-21.5 % of the episodes (seeds
# 0-2).
ROBUST_CONFIG = {
    **CONFIG,
    "n_step": 1,
    "robust": {
        **CONFIG["robust"],
        "q_lr": 1e-3,
        "policy_lr": 1e-4,
        "q_target_every": 2,
        "policy_target_every": 2,
    },
}


@pytest.fixture(scope="module")
def baselines():
    world = block_world()
    rows = evaluate(world, [make_yardstick(p) for p in ("oracle", "greedy", "random")], 200, 1)
    return world, {r["policy"]: r for r in rows}


@pytest.fixture(scope="module")
def trained(baselines, tmp_path_factory):
    world, _ = baselines
    out = {}
    for algo in ("robust", "dueling"):
        cfg = resolve_training({**(ROBUST_CONFIG if algo == "robust" else CONFIG), "algo": algo})
        run = RunDir(tmp_path_factory.mktemp(algo))
        out[algo] = Trainer(run, cfg, world, {"episodes": 200, "seed": 1}).train()
    return out


def test_the_map_is_a_real_test(baselines):
    _, base = baselines
    assert base["oracle"]["success_rate"] == 1.0
    assert base["greedy"]["violation_rate"] > 0.3  # the straight path breaks the budget
    assert base["random"]["success_rate"] < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_agents_end_well_above_random_and_beat_greedy(baselines, trained, algo):
    """The teacher target's bar (docs/results.md) on a small map: above random by a wide margin, and
    above the straight path, which solves half the starts (a policy that only learnt the straight
    route would pass the first bar, not the second)."""
    _, base = baselines
    assert trained[algo]["success_rate"] > base["random"]["success_rate"] + 0.4
    assert trained[algo]["success_rate"] > base["greedy"]["success_rate"]
    if algo == "robust":  # the constrained agent finds the detour on nearly every start
        assert trained[algo]["normalized_success"] >= 0.9


@pytest.mark.slow
def test_robust_respects_the_budget(baselines, trained):
    _, base = baselines
    assert trained["robust"]["violation_rate"] < 0.1
    assert trained["robust"]["violation_rate"] < base["greedy"]["violation_rate"]
