"""Radio model (docs/model.md, section 4): path loss, antenna patterns, geometric LoS, fading, link
budgets."""
