"""The constrained-MDP simulator (docs/model.md, section 6): world data, batched core, Gymnasium
view."""
