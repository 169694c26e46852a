"""Evaluation protocol: shared starts, the JSON schema, Wilson intervals, the paired test,
table files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.worlds import make_world
from uavtl_cli.evaluation.evaluate import evaluate
from uavtl_cli.evaluation.metrics import (
    normalized_interval,
    paired_success_test,
    wilson_interval,
)
from uavtl_cli.evaluation.rollout import evaluation_starts
from uavtl_cli.evaluation.tables import write_tables
from uavtl_cli.policies import make_yardstick
from uavtl_cli.policies.yardsticks import greedy_actions

ROW_KEYS = {
    "policy",
    "run",
    "env",
    "band",
    "episodes",
    "success_rate",
    "success_ci95",
    "oracle_success_rate",
    "normalized_success",
    "mean_steps",
    "steps_ratio_to_oracle",
    "mean_failures",
    "violation_rate",
    "timeout_rate",
}


def wilson_by_hand(k, n, z=1.959963984540054):
    """The Wilson score interval from its closed form (not scipy)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


@pytest.mark.parametrize(("k", "n"), [(50, 100), (0, 10), (10, 10), (437, 500), (1, 3)])
def test_wilson_interval(k, n):
    lo, hi = wilson_interval(k, n)
    want = wilson_by_hand(k, n)
    assert lo == pytest.approx(max(want[0], 0.0), abs=1e-9)
    assert hi == pytest.approx(min(want[1], 1.0), abs=1e-9)
    assert wilson_interval(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)


@pytest.mark.parametrize(("k", "n", "oracle"), [(40, 100, 0.92), (92, 100, 0.92), (0, 50, 0.5)])
def test_normalized_interval_is_wilson_over_the_oracle_capped_at_one(k, n, oracle):
    lo, hi = normalized_interval(k, n, oracle)
    want = wilson_by_hand(k, n)
    assert lo == pytest.approx(max(want[0], 0.0) / oracle, abs=1e-9)
    assert hi == pytest.approx(min(want[1] / oracle, 1.0), abs=1e-9)
    assert hi <= 1.0  # 92 of 100 with the oracle at 0.92: the interval stops at 1


def _mcnemar_exact(b, c):
    """The exact McNemar p-value from its closed form: twice the smaller binomial tail."""
    n, k = b + c, min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


@pytest.mark.parametrize(
    ("only_a", "only_b", "both", "neither"),
    [(12, 6, 380, 102), (0, 9, 5, 1), (7, 7, 3, 0), (30, 0, 0, 0)],
)
def test_paired_success_test_is_mcnemars_exact_test(only_a, only_b, both, neither):
    rng = np.random.default_rng(only_a * 100 + only_b)
    pairs = [(1, 0)] * only_a + [(0, 1)] * only_b + [(1, 1)] * both + [(0, 0)] * neither
    a, b = np.array(pairs, dtype=bool)[rng.permutation(len(pairs))].T
    got = paired_success_test(a, b)
    assert got[:2] == (only_a, only_b)
    assert got[2] == pytest.approx(_mcnemar_exact(only_a, only_b), rel=1e-9)
    assert paired_success_test(b, a)[2] == pytest.approx(got[2], rel=1e-12)  # symmetric


def test_paired_success_test_needs_the_same_starts():
    assert paired_success_test(np.ones(5, bool), np.ones(5, bool)) == (0, 0, 1.0)
    with pytest.raises(ValueError, match="same starts"):
        paired_success_test(np.ones(5, bool), np.ones(4, bool))


def _world():
    failure = np.zeros((20, 20), np.uint8)
    failure[5:15, 8:12] = 1  # a wall of failures between the left half and the goal
    return make_world(failure=failure, n=20, goal=(150.0, 100.0), half=15.0, max_steps=40, budget=2)


def test_starts_shared_and_fixed():
    world = _world()
    a = evaluation_starts(world, 100, 7)
    np.testing.assert_array_equal(a, evaluation_starts(world, 100, 7))
    assert not np.array_equal(a, evaluation_starts(world, 100, 8))


def test_evaluate_rows_schema_and_ordering(tmp_path):
    world = _world()
    policies = [make_yardstick(p) for p in ("oracle", "greedy", "random")]
    rows = evaluate(world, policies, 300, 3)
    assert [r["policy"] for r in rows] == ["oracle", "greedy", "random"]
    for r in rows:
        assert set(r) >= ROW_KEYS and r["episodes"] == 300 and r["run"] is None
        lo, hi = r["success_ci95"]
        assert lo <= r["success_rate"] <= hi
        assert r["oracle_success_rate"] == rows[0]["oracle_success_rate"]
    oracle, greedy, rand = rows
    assert oracle["normalized_success"] == 1.0 and oracle["steps_ratio_to_oracle"] == 1.0
    assert oracle["violation_rate"] == 0.0
    assert oracle["success_rate"] > greedy["success_rate"] > rand["success_rate"]
    assert greedy["violation_rate"] > 0  # the wall costs the greedy path its budget
    assert rows == evaluate(world, policies, 300, 3)  # deterministic, random policy included
    paths = write_tables(rows, tmp_path)
    assert sorted(p.name for p in paths) == ["eval.csv", "eval.json", "eval.md", "eval.tex"]
    assert json.loads((tmp_path / "eval.json").read_text())["rows"] == rows
    tex = (tmp_path / "eval.tex").read_text()
    assert "\\toprule" in tex and "\\bottomrule" in tex and tex.count("\\\\") >= 4
    md = (tmp_path / "eval.md").read_text().splitlines()
    assert len(md) == 2 + len(rows) and md[2].startswith("| oracle |")
    assert (tmp_path / "eval.csv").read_text().splitlines()[0].startswith("policy,run,env,band")


def test_greedy_axis_rule():
    world = _world()
    pos = np.array([[0.0, 100.0], [150.0, 0.0], [150.0, 190.0], [200.0, 100.0], [100.0, 50.0]])
    assert greedy_actions(pos, world).tolist() == [0, 2, 3, 1, 0]  # ties go along x


def test_evaluation_row_by_hand():
    """Four starts, counted by hand. Steps are averaged over the successes; the ratio to the
    oracle over the starts both solve (start 2 is left out of it: the oracle has no path
    there, and the policy did not succeed either)."""
    from dataclasses import replace

    from uavtl_cli.evaluation.metrics import evaluation_row
    from uavtl_cli.evaluation.rollout import Episodes

    ep = Episodes(
        success=np.array([True, True, False, False]),
        reached_goal=np.array([True, True, True, False]),
        steps=np.array([14, 12, 30, 40]),
        failures=np.array([0, 3, 12, 1]),
        violation=np.array([False, True, True, False]),
        timeout=np.array([False, False, False, True]),
        returns=np.array([-1.0, -2.0, -3.0, -6.0]),
    )
    oracle_steps = np.array([10, 12, -1, 20])  # -1: no path from start 2
    row = evaluation_row("p", "r", "e", "sub6", 10, ep, oracle_steps)
    assert row["episodes"] == 4 and row["d_th"] == 10
    assert row["success_rate"] == 0.5
    assert row["oracle_success_rate"] == 0.75
    assert row["normalized_success"] == pytest.approx(0.5 / 0.75)
    assert row["success_ci95"] == pytest.approx(list(wilson_by_hand(2, 4)))
    assert row["mean_steps"] == 13.0  # (14 + 12) / 2
    assert row["steps_ratio_to_oracle"] == pytest.approx(26 / 22)  # starts 0 and 1
    assert row["mean_failures"] == 4.0 and row["violation_rate"] == 0.5
    assert row["timeout_rate"] == 0.25 and row["mean_return"] == -3.0
    # nothing solved, by the policy or the oracle: null step figures (JSON has no NaN)
    nothing = replace(ep, success=np.zeros(4, bool), reached_goal=np.zeros(4, bool))
    empty = evaluation_row("p", None, "e", "sub6", 10, nothing, np.full(4, -1))
    assert empty["success_rate"] == 0.0 and empty["normalized_success"] is None
    assert empty["mean_steps"] is None and empty["steps_ratio_to_oracle"] is None
