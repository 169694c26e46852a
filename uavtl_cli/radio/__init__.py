"""Radio model (spec 4): path loss, antenna patterns, geometric LoS, fading, link budgets."""
