"""The constrained-MDP simulator (spec 6): world data, batched core, Gymnasium view."""
