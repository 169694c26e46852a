"""The numeric transfer options' ranges, checked for the command line and for a stored
transfer run's config alike (so that the check lives below both)."""

from __future__ import annotations

import math

from uavtl_cli.errors import BadInputError

# (option, lowest, highest, lowest allowed itself): finite, in range, checked before the run
# folder or the teacher is touched (an infinite noise made the learner's weights NaN)
TRANSFER_RANGES = (
    ("noise_std", 0.0, 10.0, True),
    ("theta_m", 0.0, 10_000.0, False),
    ("policy_temperature", 1e-3, 1000.0, True),  # 1e-300 made the policy's draws NaN
    ("prefill_episodes", 0, 100_000, True),
    ("advice_episodes", 1, 10_000_000, True),
    ("memory_capacity", 1, 10_000_000, True),  # 1e13 asked for terabytes
)


def check_transfer_numbers(opts: dict) -> None:
    """Each numeric transfer option finite and within ``TRANSFER_RANGES`` (None: the default)."""
    for key, low, high, closed in TRANSFER_RANGES:
        value = opts.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BadInputError(f"{key} must be a number, not {value!r}")
        above = value >= low if closed else value > low
        if not (math.isfinite(value) and above and value <= high):
            bound = ">=" if closed else ">"
            raise BadInputError(
                f"--{key.replace('_m', '').replace('_', '-')} must be finite, {bound} {low:g} and "
                f"<= {high:g}, not {value!r}"
            )
