"""Evaluation protocol (spec 11): fixed starts, batched rollouts, metrics, tables."""
