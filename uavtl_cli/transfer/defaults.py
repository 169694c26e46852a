"""Default transfer options (docs/model.md, section 10), in a module light enough for the CLI to
import."""

# noise_std: the paper says 0.1 per parameter, which erases a trained teacher's policy. The dueling
# Q network's action gaps are small, so even 0.01 halves its jumpstart
# (docs/experiments/transfer-noise.md, 5000-episode highrise teachers at mmWave, normalised:
# dueling 0.626 bare, 0.631 with 0.001, 0.384 with 0.01; robust 0.501 for any sigma <= 0.01).
# 0.001 keeps both teachers' policies.
DEFAULT_TRANSFER = {
    "noise_std": 0.001,
    "theta_m": 20.0,
    "weights": True,
    "advice": True,
    "advice_episodes": None,  # teacher advice in the first N episodes only; None: throughout
    "prefill": True,
    "prefill_episodes": 250,
    "memory_capacity": 200_000,
    "teacher_transitions": True,
    "teacher_checkpoint": "latest",
    "policy_temperature": None,  # resolved by resolve_policy_temperature
}

# A robust learner's transferred policy starts softened to logits / T (weights.py): with T = 10
# it draws its actions about as spread as a scratch learner's distance-seeking start (entropy
# 1.16-1.23 against 1.17 nats, docs/experiments/policy-temperature.md) while its greedy policy
# stays the teacher's. Without it the urban learner stayed locked into the teacher's routes where
# mmWave breaks the budget (0.048 violations to the end against scratch's 0.000, docs/results.md).
ROBUST_POLICY_TEMPERATURE = 10.0


def resolve_policy_temperature(value: float | None, algo: str, weights: bool) -> float:
    """The temperature a learner starts its transferred policy at: ``value`` if given (only a
    robust learner with weight transfer has a policy to soften), else the default for the
    algorithm (1.0, nothing to soften, for a dueling learner or one without weights)."""
    from uavtl_cli.errors import BadInputError

    if value is None:
        return ROBUST_POLICY_TEMPERATURE if algo == "robust" and weights else 1.0
    if value != 1.0 and (algo != "robust" or not weights):
        raise BadInputError(
            "--policy-temperature softens a transferred robust policy; it needs a robust "
            "teacher and weight transfer (a dueling learner's is dueling.explore_temperature "
            "in --config)"
        )
    if not value > 0:
        raise BadInputError(f"--policy-temperature must be > 0, not {value}")
    return float(value)


# A dueling learner that starts from the teacher's weights fine-tunes at a fifth of the teacher's
# learning rate unless its --config sets dueling.lr: at the teacher's 5e-4 the transferred policy
# was trained away (final success 0.034-0.130 below scratch in the three cities); at 1e-4 it
# ended +0.012 / +0.022 / -0.006 from scratch and reached the threshold sooner in every city
# (docs/results.md). The robust learner keeps the teacher's rates (measured there at those).
DUELING_FINETUNE_LR_SCALE = 0.2

# A dueling learner that starts from the teacher's weights draws its non-random actions from
# softmax(Q / tau) with tau annealed from this value to the argmax over the epsilon schedule's
# share of the run, unless its --config sets dueling.explore_temperature (docs/transfer.md,
# "Boltzmann exploration"): at epsilon 0.05 around the argmax it kept the teacher's mmWave
# violations to the end (final 0.062 / 0.100 / 0.130 in urban / highrise / dense_urban); at
# tau = 1 (one step's cost; the spread of the robust learner's softened start) they fell to
# 0.002 / 0.046 / 0.038 (seed 0; a second urban seed kept them, 0.072 against 0.054, and
# ended 0.012 higher), and tau = 0.5 kept urban's (0.052).
DUELING_EXPLORE_TEMPERATURE = 1.0
