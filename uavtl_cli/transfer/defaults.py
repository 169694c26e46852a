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
}
