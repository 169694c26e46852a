"""Reproduction profiles: how many episodes, seeds and evaluation episodes a sweep uses.

``quick`` is sized so the whole grid (three cities, one seed, the d_th sweep) finishes in about
20 minutes on a 2-core machine (docs/reproduce.md gives the measurements behind the numbers);
``paper`` uses the paper's 5000 training episodes and 500 evaluation episodes on 3 seeds.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from uavtl_cli.errors import BadInputError
from uavtl_cli.transfer.defaults import DEFAULT_TRANSFER

# The one number to change to make the quick profile longer or shorter: training episodes of
# every run (teachers, scratch baselines, transfers and the d_th sweep). With the sweep at the
# same length, its d_th = 10 point is the teacher itself (no extra run).
QUICK_EPISODES = 150
QUICK_SWEEP_EPISODES = QUICK_EPISODES

PAPER_ENVS = ("urban", "dense_urban", "highrise")
ALGOS = ("robust", "dueling")

# Transfer options of every transfer run (docs/model.md, section 10;
# uavtl_cli.transfer.api.run_transfer).
TRANSFER_OPTIONS = {
    **{k: DEFAULT_TRANSFER[k] for k in ("noise_std", "theta_m", "weights", "advice", "prefill")},
    "allow_city_mismatch": False,
}


@dataclass(frozen=True)
class Profile:
    """Everything of a sweep that is not the list of cities and seeds."""

    name: str
    episodes: int  # teachers, scratch baselines and transfer runs
    sweep_episodes: int  # the d_th sweep runs
    eval_episodes: int  # the final evaluation of every run and the evaluation tables
    seeds: int = 1
    envs: tuple[str, ...] = PAPER_ENVS
    algos: tuple[str, ...] = ALGOS
    sweep_env: str = "highrise"  # the d_th sweep runs only when this city is in the sweep
    sweep_d_th: tuple[int, ...] = (0, 5, 10, 20)
    # transfer ablations (one option off each), on the sweep city, for these teachers
    ablations: tuple[str, ...] = ("weights", "advice", "prefill")
    ablation_algos: tuple[str, ...] = ("robust",)
    # training-config keys (docs/training.md) shared by every run of the profile
    training: dict = field(default_factory=dict)
    transfer: dict = field(default_factory=lambda: dict(TRANSFER_OPTIONS))
    # the learner preset of every run (its name, recorded in each run's config.yaml) and its
    # training keys with a --config file's over them, applied over ``training``
    learner: str | None = None
    learner_keys: dict = field(default_factory=dict)


PROFILES: dict[str, Profile] = {
    "quick": Profile(
        name="quick",
        episodes=QUICK_EPISODES,
        sweep_episodes=QUICK_SWEEP_EPISODES,
        eval_episodes=500,
        seeds=1,
        training={"checkpoint_every": 10, "eval_every": 25, "eval_starts": 100},
    ),
    "paper": Profile(
        name="paper",
        episodes=5000,
        sweep_episodes=5000,
        eval_episodes=500,
        seeds=3,
        training={"checkpoint_every": 50, "eval_every": 100, "eval_starts": 100},
    ),
}


def get_profile(name: str | Profile) -> Profile:
    """A profile by name (or the profile itself, for tests and library callers)."""
    if isinstance(name, Profile):
        return name
    try:
        return PROFILES[name]
    except KeyError:
        raise BadInputError(
            f"unknown profile '{name}' (choose from {', '.join(PROFILES)})"
        ) from None


def with_learner(profile: Profile, learner: str | None, keys: dict) -> Profile:
    """``profile`` whose every run takes the learner preset ``learner`` (None: none named)
    and ``keys`` (``training.api.learner_data``: the preset's keys, a --config file's over
    them); each job still sets its own algo, episodes, seed and final_eval_episodes."""
    return replace(profile, learner=learner, learner_keys=dict(keys))


__all__ = [
    "PROFILES",
    "QUICK_EPISODES",
    "TRANSFER_OPTIONS",
    "Profile",
    "get_profile",
    "with_learner",
]
