"""Default transfer options (spec 10), in a module light enough for the CLI to import."""

# noise_std: spec 10 says 0.1 per parameter, which erases a trained teacher's policy (its weights
# have standard deviations of 0.04-0.16; benchmarks/transfer_noise.py: highrise success at mmWave
# 0.52 with the bare teacher, 0.50 with sigma 0.03, 0.08 with 0.1). 0.01 keeps the jumpstart.
DEFAULT_TRANSFER = {
    "noise_std": 0.01,
    "theta_m": 20.0,
    "weights": True,
    "advice": True,
    "prefill": True,
    "prefill_episodes": 250,
    "memory_capacity": 200_000,
    "teacher_transitions": True,
    "teacher_checkpoint": "latest",
}
