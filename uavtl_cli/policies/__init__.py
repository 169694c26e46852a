"""Policies behind one interface: the yardsticks (oracle, greedy, random) and trained agents."""

from __future__ import annotations

from uavtl_cli.errors import BadInputError

YARDSTICKS = ("oracle", "greedy", "random")


def make_yardstick(name: str):
    """A yardstick policy by name."""
    if name == "oracle":
        from uavtl_cli.policies.oracle import OraclePolicy

        return OraclePolicy()
    if name == "greedy":
        from uavtl_cli.policies.yardsticks import GreedyPolicy

        return GreedyPolicy()
    if name == "random":
        from uavtl_cli.policies.yardsticks import RandomPolicy

        return RandomPolicy()
    raise BadInputError(f"unknown policy '{name}' (choose from {', '.join(YARDSTICKS)})")
