"""Default transfer options (spec 10), in a module light enough for the CLI to import."""

# noise_std: spec 10 says 0.1 per parameter, which erases a trained teacher's policy. The dueling
# Q network's action gaps are small, so even 0.01 halves its jumpstart
# (benchmarks/transfer_noise.py, 5000-episode highrise teachers at mmWave, normalised: dueling
# 0.626 bare, 0.631 with 0.001, 0.384 with 0.01; robust 0.501 for any sigma <= 0.01).
# 0.001 keeps both teachers' policies.
DEFAULT_TRANSFER = {
    "noise_std": 0.001,
    "theta_m": 20.0,
    "weights": True,
    "advice": True,
    "prefill": True,
    "prefill_episodes": 250,
    "memory_capacity": 200_000,
    "teacher_transitions": True,
    "teacher_checkpoint": "latest",
    "policy_temperature": 1.0,
}

# A dueling learner that starts from the teacher's weights fine-tunes at a fifth of the teacher's
# learning rate unless its --config sets dueling.lr: at the teacher's 5e-4 the transferred policy
# was trained away (final success 0.034-0.130 below scratch in the three cities); at 1e-4 it
# ended +0.012 / +0.022 / -0.006 from scratch and reached the threshold sooner in every city
# (docs/results.md). The robust learner keeps the teacher's rates (measured there at those).
DUELING_FINETUNE_LR_SCALE = 0.2
