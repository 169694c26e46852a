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
    "observe_time": Field(
        "bool",
        False,
        "the agent also sees its own step count t / N_max (a time-aware state: the time limit "
        "becomes part of the MDP and ends it, instead of an unseen truncation; off = the paper)",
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
    "probe_start_share": Field(
        "float",
        0.0,
        "share of the training episodes that start at a point of the agent's own failed greedy "
        "flights: at every periodic evaluation it also flies probe_starts greedy flights from "
        "new uniform starts, and the points of those that fail are the pool (0 = off; "
        "uavtl_cli/training/probe_starts.py)",
        0.0,
        1.0,
    ),
    "probe_starts": Field(
        "int",
        100,
        "greedy probe flights per periodic evaluation (with probe_start_share)",
        1,
        MAX_EVAL_EPISODES,
    ),
    "n_step": Field("int", 10, "N1: steps of the n-step returns", 1, 1000),
    "discount": Field("float", 0.99, "alpha: discount factor", 0.0, 1.0),
    "batch_size": Field("int", 32, "minibatch size", 1, 65536),
    "learning_starts": Field("int", 500, "transitions stored before the first update", 1),
    "train_every": Field("int", 1, "environment steps per gradient update", 1),
    "priority_eta": Field("float", 0.9, "eta: weight of the max in window priorities", 0.0, 1.0),
    "priority_alpha": Field("float", 0.6, "priority exponent", 0.0, 1.0),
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
        "lr_schedule": Field(
            "str",
            "linear",
            "shape of the annealing of q_lr and policy_lr to their end values: linear, or cosine "
            "(half a cosine: the rates spend the last tenth of the run near their end values)",
            choices=("linear", "cosine"),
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
        "init_temperature_m": Field(
            "float", 10.0, "distance-seeking init: pi ~ exp(-d(q')/T)", 0.0, exclusive_minimum=True
        ),
        "init_steps": Field("int", 400, "supervised steps of the distance-seeking init", 0),
        "q_prior_steps": Field(
            "int",
            0,
            "supervised steps fitting Q_C to the free-space cost-to-go "
            "of the distance-seeking path (0 = off)",
            0,
        ),
        "budget_scale": Field(
            "float",
            1.0,
            "the constraint bounds budget_scale x d_th expected failures",
            0.0,
            1.0,
        ),
        "act_ahead": Field(
            "bool",
            True,
            "inside an episode the update draws the next action from the policy before its own "
            "step, and the next minibatch before the next transition is stored, so the policy "
            "process overlaps the parent (about 1.7x faster); false = the order of Chow et al. "
            "and of uavtl before 2026-12-18 (act after the step, sample after storing)",
        ),
        "failure_cost": Field(
            "float",
            1.0,
            "lambda: the robust agent's cost is c + lambda d, so failures are priced in the "
            "objective as well as bounded by the constraint (1 = the dueling agent's reward, "
            "docs/model.md, section 6; 0 = the paper: failures only in the constraint)",
            0.0,
        ),
        "timeout_cost": Field(
            "float",
            0.0,
            "P: with observe_time, a flight that reaches N_max without arriving pays, on its "
            "last move, alpha times its free-space cost-to-go plus P, so the time-aware MDP "
            "prices not arriving instead of ending for free (0 = no terminal cost)",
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
        "policy_warmup_episodes": Field(
            "int", 0, "episodes before the first policy update (Q_C and Q_D learn first)", 0
        ),
        "explore_temperature": Field(
            "float",
            1.0,
            "T_e: training draws its actions from softmax(logits / T_e) instead of pi_hat, so "
            "the agent keeps exploring after distillation has made pi_hat sharp (1 = pi_hat; "
            "evaluation stays greedy)",
            0.0,
            exclusive_minimum=True,
        ),
        "explore_temperature_from": Field(
            "int",
            0,
            "the training episode from which T_e applies (before it, draws come from pi_hat): "
            "late exploration for an agent locked into its routes once pi_hat is sharp",
            0,
        ),
        "count_bonus": Field(
            "float",
            0.0,
            "kappa: training draws its actions from softmax(log pi + kappa / sqrt(1 + N)), N the "
            "agent's own training moves with that action from that lattice cell (one move wide, "
            "the geometry alone), so the actions it has seldom tried where it flies get tried; "
            "the behaviour only: Q targets and the greedy evaluation are unchanged (0 = off)",
            0.0,
        ),
        "cost_bonus": Field(
            "float",
            0.0,
            "beta: Q_C learns the cost c + lambda d - beta_t / sqrt(1 + N), N the agent's own "
            "earlier training moves with that action from that lattice cell, so the targets "
            "carry an optimism for seldom-tried moves back along the routes that reach them "
            "(beta_t annealed linearly from beta to 0 at cost_bonus_until; 0 = off)",
            0.0,
        ),
        "cost_bonus_until": Field(
            "float",
            0.5,
            "the share of the run at whose end the cost bonus has been annealed to 0 (the "
            "replay still holds costs with the bonus until it has turned over)",
            0.0,
            1.0,
            exclusive_minimum=True,
        ),
        "model_share": Field(
            "float",
            0.0,
            "rows of the agent's own experience model per minibatch, as a share of batch_size, "
            "added to the replayed rows: transitions (of model_steps moves) of uniformly drawn "
            "moves from replayed places whose arrival the agent has measured (per lattice "
            "cell one move wide: the failures seen on arrival, the cells found blocked; no "
            "map), so Q_C learns the moves it has not tried (Dyna; 0 = off)",
            0.0,
            4.0,
        ),
        "model_steps": Field(
            "int",
            1,
            "moves of each experience-model row: after its drawn first move it goes on with "
            "the agent's cost-greedy move (argmin Q_C) through the model, like the replay's "
            "n-step rows, stopping at the goal or before a move into a place not yet measured",
            1,
            1000,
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
        "straight_share": Field(
            "float",
            0.0,
            "probability that a training move is the free-space move toward the goal (the "
            "greedy yardstick's, no map needed) instead of a draw from pi_hat: flights that cut "
            "through failures to save moves, whose cost Q_C otherwise rarely sees (0 = pi_hat; "
            "evaluation stays greedy)",
            0.0,
            maximum=1.0,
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
    check_combinations(cfg, source)
    return cfg


def check_combinations(cfg: dict[str, Any], source: str) -> None:
    """Refuse keys that are valid alone but not together (for a transfer learner too, whose
    ``--config`` lands on its teacher's config). Configs made before a key existed lack it."""
    robust = cfg["robust"]
    observe_time = cfg.get("observe_time", False)
    if robust.get("timeout_cost", 0.0) > 0 and not observe_time:
        # a position-only agent bootstraps through the time limit: a terminal cost there
        # would be a cost its state cannot predict
        raise BadInputError(f"{source}: robust.timeout_cost needs observe_time: true")
    if robust.get("model_share", 0.0) > 0:
        if observe_time:  # the model knows places, not the clock a transition would need
            raise BadInputError(f"{source}: robust.model_share needs observe_time: false")
        if robust.get("cost_bonus", 0.0) > 0:  # the model's rows would lack the bonus
            raise BadInputError(
                f"{source}: robust.model_share and robust.cost_bonus exclude each other"
            )
