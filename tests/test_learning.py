"""Learning on a small map: both agents end well above the random policy; the robust agent
should respect the failure budget that the straight (greedy) path breaks."""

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
    # 150 episodes sat where the robust agent's learning takes hold: on an AVX2 host it ended
    # at 0.44 / 0.47 / 0.81 success for seeds 0 / 1 / 2 (random 0.08), at 200 at 0.79-0.82
    "episodes": 200,
    "eval_every": 50,
    "eval_starts": 40,
    "final_eval_episodes": 200,
    "learning_starts": 200,
    "checkpoint_every": 150,
    "n_step": 5,
    "robust": {"q_prior_steps": 400, "policy_warmup_episodes": 20, "q_lr": 3e-4, "policy_lr": 1e-5},
    "dueling": {"epsilon_fraction": 0.5, "lr": 1e-3},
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
        cfg = resolve_training({**CONFIG, "algo": algo})
        run = RunDir(tmp_path_factory.mktemp(algo))
        out[algo] = Trainer(run, cfg, world, {"episodes": 200, "seed": 1}).train()
    return out


def test_the_map_is_a_real_test(baselines):
    _, base = baselines
    assert base["oracle"]["success_rate"] == 1.0
    assert base["greedy"]["violation_rate"] > 0.3  # the straight path breaks the budget
    assert base["random"]["success_rate"] < 0.1


@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_agents_end_well_above_random(baselines, trained, algo):
    _, base = baselines
    assert trained[algo]["success_rate"] > base["random"]["success_rate"] + 0.4


@pytest.mark.xfail(
    strict=True,
    reason="issue 4: after 200 episodes on this map (budget 2) the robust agent still breaks "
    "the budget in 17-21.5 % of the evaluation episodes (seeds 0-2; greedy: 50 %): the strips "
    "south and west of the block need opposite first moves (east, north) and it learns the "
    "detour in one strip only, flying the other straight through the block with 10 failures "
    "(docs/training.md, 'Where the small map's violations come from' and 'The agent learns "
    "one direction for both strips')",
)
def test_robust_respects_the_budget(baselines, trained):
    _, base = baselines
    assert trained["robust"]["violation_rate"] < 0.1
    assert trained["robust"]["violation_rate"] < base["greedy"]["violation_rate"]
