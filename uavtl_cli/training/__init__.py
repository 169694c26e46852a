"""Training runs: run folders, checkpoints, the episode loop (spec 9, 11, 12)."""
