"""Training runs: run folders, checkpoints, the episode loop (docs/model.md, sections 9, 11 and
12)."""
