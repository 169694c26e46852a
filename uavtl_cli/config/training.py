"""Training configuration (docs/model.md, section 9, and docs/training.md): schema, defaults,
validation.

A ``--config FILE.yaml`` sets any subset of these keys; command-line flags override the file.
Where the paper's value did not work here the default differs and the paper's value is named in
the key's doc (docs/training.md tells what was measured).
"""

from __future__ import annotations

from typing import Any

from uavtl_cli.config.scenario import merge_validated
from uavtl_cli.config.schema import MAX_EVAL_EPISODES, Field, Schema, defaults
from uavtl_cli.errors import BadInputError

# Upper bounds that keep a typo from asking for more memory than a machine has (a replay of
# 10**9 transitions, a layer 10**9 wide) and ending in the kernel's OOM kill with no message.
MAX_REPLAY = 10_000_000
MAX_WIDTH = 16_384

# "0" or "1" in the environment overrides ``policy_process: null`` (auto); a sweep that runs one
# job per core sets "0". Defined here, in a module that imports neither torch nor Numba, so a
# sweep worker can name it before Numba reads its thread count (reproduce.jobs.single_threaded).
POLICY_PROCESS_ENV = "UAVTL_POLICY_PROCESS"

TRAIN_SCHEMA: Schema = {
    "algo": Field(
        "str", "robust", "robust (Lyapunov) or dueling (benchmark)", choices=("robust", "dueling")
    ),
    "episodes": Field("int", 5000, "training episodes", 1, 10_000_000),
    "seed": Field("int", 0, "training seed (networks, starts, exploration, replay)", 0, 2**63 - 1),
    "torch_threads": Field(
        "int", 1, "torch CPU threads (1 is fastest for these small nets)", 1, 256
    ),
    "policy_process": Field(
        "bool",
        None,
        "run the robust agent's policy step in a second process, beside the Q update (speed "
        "only: the same weights bit for bit); null = auto: on for CPU runs of 1000+ episodes "
        "with one torch thread on 2+ cores",
        nullable=True,
    ),
    "position_octaves": Field(
        "int",
        6,
        "Fourier position features sin/cos(2^k pi x), k < octaves, for every network "
        "(0 = the raw position, as in the paper)",
        0,
        12,
    ),
    "long_start_share": Field(
        "float",
        None,
        "share of the training episodes that start far from the goal (at least "
        "long_start_min_steps free-space moves away and within N_max), the rest uniform; "
        "evaluation starts are always uniform (null = the algorithm's: 0.3 for robust, 0 for "
        "dueling, uavtl_cli.training.curriculum; 0 = uniform training starts)",
        0.0,
        1.0,
        nullable=True,
    ),
    "long_start_min_steps": Field(
        "int",
        None,
        "the free-space moves to the goal from which a training start counts as far (null = "
        "0.7 x the longest mission the world holds: 70 with N_max = 100)",
        1,
        nullable=True,
    ),
    "n_step": Field("int", 10, "N1: steps of the n-step returns", 1, 1000),
    "discount": Field("float", 0.99, "alpha: discount factor", 0.0, 1.0),
    "batch_size": Field("int", 32, "minibatch size", 1, 65536),
    "learning_starts": Field("int", 500, "transitions stored before the first update", 1),
    "train_every": Field("int", 1, "environment steps per gradient update", 1),
    "priority_eta": Field("float", 0.9, "eta: weight of the max in window priorities", 0.0, 1.0),
    "priority_exponent": Field(
        "float", 0.6, "the exponent of the sampling priorities (Schaul et al.)", 0.0, 1.0
    ),
    "priority_beta_start": Field("float", 0.4, "importance-weight exponent at the start", 0.0, 1.0),
    "priority_beta_end": Field(
        "float", 1.0, "importance-weight exponent at the end (annealed linearly)", 0.0, 1.0
    ),
    "checkpoint_every": Field("int", 50, "episodes between checkpoints", 1),
    "eval_every": Field("int", 100, "episodes between periodic greedy evaluations", 1),
    "eval_starts": Field(
        "int", 100, "fixed evaluation starts used by the periodic evaluation", 1, MAX_EVAL_EPISODES
    ),
    "final_eval_episodes": Field(
        "int", 500, "episodes of the final evaluation", 1, MAX_EVAL_EPISODES
    ),
    "select_starts": Field(
        "int",
        100,
        "starts (apart from the standard ones) on which every periodic evaluation also scores "
        "the agent; the best-scoring weights are kept as checkpoints/best.pt (0 = off)",
        0,
        MAX_EVAL_EPISODES,
    ),
    "robust": {
        "replay_size": Field("int", 200_000, "replay capacity", 1, MAX_REPLAY),
        "q_lr": Field(
            "float",
            1e-4,
            "Adam learning rate of Q_C and Q_D (paper 1e-4)",
            0.0,
            exclusive_minimum=True,
        ),
        "policy_lr": Field(
            "float",
            1e-4,
            "Adam learning rate of the policy (paper 1e-6)",
            0.0,
            exclusive_minimum=True,
        ),
        "q_lr_end": Field(
            "float",
            1e-5,
            "q_lr annealed linearly to this value over the run (null = constant, as in the paper)",
            0.0,
            exclusive_minimum=True,
            nullable=True,
        ),
        "policy_lr_end": Field(
            "float",
            1e-6,
            "policy_lr annealed linearly to this value over the run (null = constant, as in "
            "the paper); a policy slower than its critics late in training is the two-timescale "
            "setting of the convergence proofs (Chow et al. 2018)",
            0.0,
            exclusive_minimum=True,
            nullable=True,
        ),
        "q_hidden": Field(
            "ints",
            [128, 128, 64],
            "hidden widths of Q_C and Q_D (paper 64, 64, 32; twice as wide was safer in training "
            "on every city, docs/training.md)",
            1,
            MAX_WIDTH,
        ),
        "policy_hidden": Field(
            "ints", [512, 256, 128, 128, 64, 64, 32], "hidden widths of pi", 1, MAX_WIDTH
        ),
        "policy_target_every": Field("int", 5, "episodes between policy target copies", 1),
        "q_target_every": Field("int", 25, "episodes between Q_C/Q_D target copies", 1),
        "init": Field(
            "str",
            "distance",
            "the policy's start, fitted for init_steps on random positions before training: "
            "distance = pi ~ exp(-d(q')/T) (distance-seeking), paper = pi ~ 1/d(q'), the "
            "paper's inverse distance (appendix A; nearly uniform over the moves)",
            choices=("distance", "paper"),
        ),
        "init_temperature_m": Field(
            "float",
            10.0,
            "T of the distance-seeking init (init: distance): pi ~ exp(-d(q')/T)",
            0.0,
            exclusive_minimum=True,
        ),
        "init_steps": Field("int", 400, "supervised steps of the policy's initial fit", 0),
        "failure_cost": Field(
            "float",
            1.0,
            "lambda: the robust agent's cost is c + lambda d, so failures are priced in the "
            "objective as well as bounded by the constraint (1 = the dueling agent's reward, "
            "docs/model.md, section 6; 0 = the paper: failures only in the constraint)",
            0.0,
        ),
        "constraint_discount": Field(
            "float",
            1.0,
            "discount of the failures d in Q_D, its n-step sums and Q_T: 1.0 counts failures "
            "as the budget and the paper's constraint do (null = alpha)",
            0.0,
            1.0,
            nullable=True,
        ),
        "q_c_residual": Field(
            "bool", True, "Q_C = network + free-space cost-to-go (the network learns the rest)"
        ),
        "twin_constraint": Field(
            "bool",
            True,
            "two Q_D networks; the safe policy, eps' and the Q_D targets use their maximum "
            "(TD3's clipped double Q, for a cost), against the LP's pull toward actions whose "
            "Q_D is too low (the paper: one Q_D, false)",
        ),
        "cost_trace_cut": Field(
            "float",
            0.5,
            "delta: Q_C's n-step target is cut at the first move inside its window that costs "
            "more than delta above the cost-greedy move by the online Q_C, and bootstraps "
            "there with the cost-greedy move (Watkins's Q(lambda) cut, in cost units; Q_D "
            "keeps its whole window; null = off, the paper's uncorrected n-step targets; 0.5, "
            "one move's cost, is the default since 2026-12-23, runs made before keep null)",
            0.0,
            nullable=True,
        ),
    },
    "dueling": {
        "replay_size": Field("int", 100_000, "replay capacity", 1, MAX_REPLAY),
        "lr": Field(
            "float",
            5e-4,
            "Adam learning rate (paper 0.01, which diverges here)",
            0.0,
            exclusive_minimum=True,
        ),
        "hidden": Field(
            "ints", [512, 256, 128, 128], "hidden widths; the last feeds V and A", 1, MAX_WIDTH
        ),
        "target_every": Field("int", 10, "episodes between target copies", 1),
        "epsilon_start": Field("float", 1.0, "epsilon-greedy at the start", 0.0, 1.0),
        "epsilon_end": Field("float", 0.05, "epsilon-greedy at the end of the decay", 0.0, 1.0),
        "epsilon_fraction": Field(
            "float", 0.4, "share of episodes over which epsilon decays", 0.0, 1.0
        ),
        "param_noise_std": Field(
            "float",
            0.0,
            "Gaussian parameter noise std for acting (0 = off; the paper uses 0.1 at mmWave)",
            0.0,
        ),
        "explore_temperature": Field(
            "float",
            0.0,
            "tau: besides epsilon, draw the non-random actions from softmax(Q / tau) (tau in "
            "units of the per-step cost), annealed linearly to greedy over epsilon_fraction, so "
            "a learner started from trained Q explores near its best actions (0 = argmax)",
            0.0,
        ),
        "explore_temperature_fraction": Field(
            "float",
            None,
            "share of episodes over which tau anneals to the argmax (null = epsilon_fraction)",
            0.0,
            1.0,
            nullable=True,
        ),
        "loss": Field("str", "huber", "huber or mse", choices=("huber", "mse")),
    },
}


def resolve_training(
    data: dict[str, Any] | None, source: str = "training config"
) -> dict[str, Any]:
    """Training defaults overlaid with ``data`` (validated like a scenario)."""
    cfg = defaults(TRAIN_SCHEMA)
    if data:
        if not isinstance(data, dict):
            raise BadInputError(f"{source}: the top level must be a mapping of keys")
        merge_validated(TRAIN_SCHEMA, cfg, data, source)
    return cfg
