"""Evaluation protocol (docs/model.md, section 11): fixed starts, batched rollouts, metrics,
tables."""
