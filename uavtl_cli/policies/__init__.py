"""Policies behind one interface: the yardsticks (oracle, greedy, random; and the priced tree on
request) and trained agents."""

from __future__ import annotations

from uavtl_cli.errors import BadInputError

YARDSTICKS = ("oracle", "greedy", "random")  # evaluated beside every run
EXTRA_YARDSTICKS = ("priced-tree",)  # only when named (``uavtl eval --policy priced-tree``)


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
    if name == "priced-tree":
        from uavtl_cli.policies.priced_tree import PricedTreePolicy

        return PricedTreePolicy()
    names = ", ".join(YARDSTICKS + EXTRA_YARDSTICKS)
    raise BadInputError(f"unknown policy '{name}' (choose from {names})")
