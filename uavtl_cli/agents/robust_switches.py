"""The robust section's optional switches, as the agent reads them from a run's config.

Why one place: a run folder's config.yaml holds the keys of the day it was made, and a run
must resume and evaluate as it was trained, so a switch added later reads as the code before
it behaved when its key is absent. Each default below is that behaviour (new configs get
their defaults from config/training.py, which may differ). The agent reads them once, when it
is made (``RobustDDQN.switches``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class RobustSwitches:
    act_ahead: bool = True  # the update acted ahead at s' already
    failure_cost: float = 0.0  # failures priced in the constraint only
    timeout_cost: float = 0.0  # no price for not arriving
    straight_share: float = 0.0  # every training move drawn from pi_hat
    count_bonus: float = 0.0  # no count-based optimism in the draws
    cost_bonus: float = 0.0  # no optimism in the stored costs
    model_share: float = 0.0  # no experience-model rows
    model_steps: int = 1
    cost_trace_cut: float | None = None  # uncut Q_C targets
    twin_constraint: bool = False  # one Q_D
    explore_temperature: float = 1.0  # draws from pi_hat itself
    explore_temperature_from: int = 0
    lr_schedule: str = "linear"

    @classmethod
    def of(cls, robust: dict) -> RobustSwitches:
        """The switches of a config's ``robust`` section (absent keys: the defaults above)."""
        values = {}
        for field in fields(cls):
            value = robust.get(field.name, field.default)
            if value is not None and field.default is not None:
                value = type(field.default)(value)
            values[field.name] = value
        return cls(**values)
