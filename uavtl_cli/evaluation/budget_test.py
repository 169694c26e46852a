"""Is one learner over the failure budget in fewer training episodes than another, beyond chance?

Why: the safety claims (robust against dueling; transfer against scratch)
compare counts of a few dozen over-budget episodes in 5000, and a difference of five episodes
is inside the counts' own spread (a count of 40 varies by about its square root). A verdict
read off the means alone cannot tell such a difference from a real one.

Each training episode is a trial, over the budget or not. Fisher's exact test on the 2 x 2
table (``scipy.stats.fisher_exact``) gives the one-sided p-value that the first learner's rate
is lower (small: evidence that it is safer) and the two-sided p-value of any difference (small:
the two differ, in whichever direction). Seeds of one configuration are pooled by summing their
counts. The test measures the counting noise of the episodes only: the episodes of one run are
not independent trials (they share the learner's state), and the spread between seeds, which
the ``± SD`` beside it shows, is not in it, so a small p-value is necessary for a claim, not
sufficient.
"""

from __future__ import annotations

from scipy.stats import fisher_exact

from uavtl_cli.errors import BadInputError


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not float(value).is_integer() or value < 0:
        raise BadInputError(f"{name} must be a whole number >= 0, not {value!r}")
    return int(value)


def over_budget_test(a_over: int, a_episodes: int, b_over: int, b_episodes: int) -> dict | None:
    """{"p_lower": P(a's rate is not lower | the table), "p_two_sided": ...} for ``a_over`` of
    ``a_episodes`` against ``b_over`` of ``b_episodes``; None when either side has no episodes."""
    counts = [
        _count(v, n)
        for v, n in (
            (a_over, "a_over"),
            (a_episodes, "a_episodes"),
            (b_over, "b_over"),
            (b_episodes, "b_episodes"),
        )
    ]
    a_over, a_episodes, b_over, b_episodes = counts
    if a_over > a_episodes or b_over > b_episodes:
        raise BadInputError(
            f"more episodes over the budget than episodes ({a_over} of {a_episodes}, "
            f"{b_over} of {b_episodes})"
        )
    if a_episodes == 0 or b_episodes == 0:
        return None
    table = [[a_over, a_episodes - a_over], [b_over, b_episodes - b_over]]
    return {
        "p_lower": float(fisher_exact(table, alternative="less").pvalue),
        "p_two_sided": float(fisher_exact(table, alternative="two-sided").pvalue),
    }


def p_value_text(p_lower: float | None, p_two_sided: float | None, first: str) -> str:
    """The p-values as a table cell: "p (TL lower) 0.012, two-sided 0.024"; "-" without a test."""
    if p_lower is None:
        return "-"
    return f"p ({first} lower) {p_lower:.3g}, two-sided {p_two_sided:.3g}"


__all__ = ["over_budget_test", "p_value_text"]
