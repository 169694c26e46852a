"""How the robust agent's behaviour policy departs from pi_hat when it explores.

Both act on the probabilities only (never on the networks), so a training draw can be
changed without changing what the agent learns from; an action pi_hat gives probability 0
keeps it in both.
"""

from __future__ import annotations

import numpy as np


def count_boosted(p: np.ndarray, counts: np.ndarray, bonus: float) -> np.ndarray:
    """softmax(log p + bonus / sqrt(1 + N(a))): the policy with the actions it has taken least
    often from this place drawn more often (a count-based optimism in the behaviour only, as
    UCB draws it; an action that pi_hat gives probability 0 keeps it)."""
    with np.errstate(divide="ignore"):
        logits = np.log(p) + bonus / np.sqrt(1.0 + counts)
    q = np.exp(logits - logits.max())
    return q / q.sum()


def softened(p: np.ndarray, temperature: float) -> np.ndarray:
    """softmax(log p / T), i.e. the policy at temperature T, from its probabilities (an action
    that pi_hat gives probability 0 keeps it)."""
    with np.errstate(divide="ignore"):
        logits = np.log(p) / temperature
    q = np.exp(logits - logits.max())
    return q / q.sum()
