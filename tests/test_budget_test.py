"""Fisher's exact test of over-budget counts (evaluation/budget_test.py) against brute force."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from uavtl_cli.errors import BadInputError
from uavtl_cli.evaluation.budget_test import over_budget_test, p_value_text


def brute_force(a: int, n: int, b: int, m: int) -> tuple[float, float]:
    """Every table with the observed margins, weighted by its hypergeometric probability:
    (P(first count <= a), P(tables no more likely than the observed one))."""
    over = a + b
    lo, hi = max(0, over - m), min(n, over)
    pmf = {x: comb(n, x) * comb(m, over - x) / comb(n + m, over) for x in range(lo, hi + 1)}
    lower = sum(p for x, p in pmf.items() if x <= a)
    two = sum(p for p in pmf.values() if p <= pmf[a] * (1 + 1e-7))
    return min(lower, 1.0), min(two, 1.0)


def test_p_values_match_brute_force_on_random_tables():
    rng = np.random.default_rng(3)
    for _ in range(300):
        n, m = (int(v) for v in rng.integers(1, 60, 2))
        a, b = int(rng.integers(0, n + 1)), int(rng.integers(0, m + 1))
        lower, two = brute_force(a, n, b, m)
        result = over_budget_test(a, n, b, m)
        assert result["p_lower"] == pytest.approx(lower, rel=1e-9, abs=1e-12)
        assert result["p_two_sided"] == pytest.approx(two, rel=1e-9, abs=1e-12)


def test_direction_and_size_of_the_evidence():
    # 10 against 40 of 5000: strong evidence that the first is lower, none that it is higher
    safer = over_budget_test(10, 5000, 40, 5000)
    assert safer["p_lower"] < 1e-4 and safer["p_two_sided"] < 1e-4
    worse = over_budget_test(40, 5000, 10, 5000)
    assert worse["p_lower"] > 0.999 and worse["p_two_sided"] == pytest.approx(safer["p_two_sided"])
    # five episodes apart in forty: inside the counts' spread
    close = over_budget_test(40, 5000, 45, 5000)
    assert 0.2 < close["p_lower"] < 0.5 and close["p_two_sided"] > 0.5
    equal = over_budget_test(7, 100, 7, 100)
    assert equal["p_two_sided"] == pytest.approx(1.0) and equal["p_lower"] > 0.5


def test_no_episodes_and_bad_counts():
    assert over_budget_test(0, 0, 3, 10) is None and over_budget_test(1, 5, 0, 0) is None
    assert p_value_text(None, None, "TL") == "-"
    for bad in ((6, 5, 0, 5), (-1, 5, 0, 5), (1.5, 5, 0, 5), (True, 5, 0, 5)):
        with pytest.raises(BadInputError):
            over_budget_test(*bad)
    assert over_budget_test(2.0, 5, np.int64(1), 5) is not None  # whole floats and NumPy ints


def test_text_names_the_first_learner():
    text = p_value_text(0.01234, 0.02468, "TL")
    assert text == "p (TL lower) 0.0123, two-sided 0.0247"
