"""Evaluate policies on one world from the standard starts (the library behind ``uavtl eval``)."""

from __future__ import annotations

from collections.abc import Sequence

from uavtl_cli.evaluation.metrics import evaluation_row
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.policies.base import Policy
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.sim.world import World


def evaluate(world: World, policies: Sequence[Policy], episodes: int, seed: int) -> list[dict]:
    """One row per policy; all share the starts and the oracle's solution of them."""
    starts = evaluation_starts(world, episodes, seed)
    best = oracle_steps(world, starts)
    rows = []
    for policy in policies:
        eps = rollout(policy, world, starts, seed)
        rows.append(
            evaluation_row(
                policy.name, policy.run, world.env, world.band, world.failure_budget, eps, best
            )
        )
    return rows


def scenario_validity(city, episodes: int | None = None, seed: int | None = None) -> list[dict]:
    """The validity checks per band (docs/model.md, section 8): oracle and greedy success on the
    standard starts, failure share, and the share of cells where the two bands' failure maps
    differ."""
    from uavtl_cli.policies.yardsticks import GreedyPolicy
    from uavtl_cli.sim.world import world_from_city

    ev = city.cfg["evaluation"]
    episodes = episodes or ev["episodes"]
    seed = ev["seed"] if seed is None else seed
    differ = None
    if {"sub6", "mmwave"} <= set(city.bands):
        differ = float((city.bands["sub6"].failure != city.bands["mmwave"].failure).mean())
    out = []
    for band in city.bands:
        world = world_from_city(city, band)
        greedy_row = evaluate(world, [GreedyPolicy()], episodes, seed)[0]
        oracle = greedy_row["oracle_success_rate"]
        greedy = greedy_row["success_rate"]
        share = float(city.bands[band].failure.mean())
        checks = {
            "oracle >= 0.80": oracle >= 0.80,
            "greedy <= 0.75 oracle": greedy <= 0.75 * oracle,
            "failures 5-40 %": 0.05 <= share <= 0.40,
        }
        if differ is not None:
            checks["bands differ >= 15 %"] = differ >= 0.15
        out.append(
            {
                "band": band,
                "oracle_success": oracle,
                "greedy_success": greedy,
                "greedy_over_oracle": greedy / oracle if oracle > 0 else float("nan"),
                "failure_share": share,
                "bands_differ": differ,
                "checks": checks,
            }
        )
    return out
