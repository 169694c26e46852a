"""Evaluation rows (docs/model.md, sections 11-12): success with a Wilson interval, normalisation by
the oracle."""

from __future__ import annotations

import numpy as np
from scipy.stats import binomtest

from uavtl_cli.evaluation.rollout import Episodes


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy's implementation)."""
    ci = binomtest(int(successes), int(n)).proportion_ci(
        confidence_level=confidence, method="wilson"
    )
    return float(ci.low), float(ci.high)


def normalized_interval(
    successes: int, n: int, oracle_rate: float, confidence: float = 0.95
) -> tuple[float, float]:
    """Wilson interval of ``successes`` in ``n`` starts over the oracle's success rate on the
    same starts. The oracle is deterministic, so its rate is fixed, not sampled; and its exact
    search solves every start any policy can, so the upper end is capped at 1."""
    low, high = wilson_interval(successes, n, confidence)
    return low / oracle_rate, min(high / oracle_rate, 1.0)


def paired_success_test(a: np.ndarray, b: np.ndarray) -> tuple[int, int, float]:
    """Two policies flown from the same starts: the starts only ``a`` solves, those only ``b``
    solves, and the exact McNemar p-value (two-sided binomial test of the discordant starts).
    Why: two success rates of 500 starts each that differ by 0.01 tell nothing unpaired (Fisher
    p about 0.7); pairing by start removes the starts both solve or both fail."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes need the same starts: shapes {a.shape} and {b.shape}")
    only_a, only_b = int((a & ~b).sum()), int((b & ~a).sum())
    if only_a + only_b == 0:
        return 0, 0, 1.0
    return only_a, only_b, float(binomtest(only_a, only_a + only_b).pvalue)


def finite_or_none(value: float | None) -> float | None:
    """A table cell: the number, or None (JSON null) for NaN, infinity or no value."""
    return None if value is None or not np.isfinite(value) else float(value)


def evaluation_row(
    policy: str,
    run: str | None,
    env: str,
    band: str,
    d_th: int,
    episodes: Episodes,
    oracle_steps: np.ndarray,
) -> dict:
    """One ROW of eval.json. ``oracle_steps`` is the oracle's fewest steps per start (-1: none)."""
    n = len(episodes.success)
    k = int(episodes.success.sum())
    oracle_ok = oracle_steps >= 0
    oracle_rate = float(oracle_ok.mean())
    rate = k / n
    both = episodes.success & oracle_ok
    mean_steps = float(episodes.steps[episodes.success].mean()) if k else float("nan")
    ratio = (
        float(episodes.steps[both].mean() / oracle_steps[both].mean())
        if both.any() and oracle_steps[both].mean() > 0
        else float("nan")
    )
    return {
        "policy": policy,
        "run": run,
        "env": env,
        "band": band,
        "d_th": int(d_th),
        "episodes": n,
        "success_rate": rate,
        "success_ci95": list(wilson_interval(k, n)),
        "oracle_success_rate": oracle_rate,
        "normalized_success": finite_or_none(rate / oracle_rate if oracle_rate > 0 else None),
        "mean_steps": finite_or_none(mean_steps),
        "steps_ratio_to_oracle": finite_or_none(ratio),
        "mean_failures": float(episodes.failures.mean()),
        "violation_rate": float(episodes.violation.mean()),
        "timeout_rate": float(episodes.timeout.mean()),
        "mean_return": float(episodes.returns.mean()),
    }
