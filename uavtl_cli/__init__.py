"""uavtl: connectivity-aware UAV path design with deep RL and transfer learning.

The package is layered along the pipeline, each layer importing only those before it (checked
by ``lint-imports``, the contract in pyproject.toml): ``config`` (scenarios, training keys,
run-format migration) -> ``city`` (buildings, sites) -> ``radio`` (path loss, antennas, LoS) ->
``maps`` (Monte Carlo outage maps, HDF5 cache) -> ``sim`` (the constrained MDP, Gymnasium envs)
-> ``policies`` (yardsticks) -> ``agents`` (robust and dueling DDQN) -> ``evaluation`` ->
``training`` (run folders, the loop) -> ``transfer`` (advice, memory, metrics) -> ``plotting``
-> ``report`` -> ``reproduce`` -> ``cli``. Beneath them all: ``errors``, ``io``, ``seeding``,
``signals``, ``progress`` and ``machine``.
Heavy modules (Numba kernels, h5py, matplotlib) are imported lazily so that ``uavtl --help``
stays fast. Importing the package registers the Gymnasium id ``uavtl/UAVPath-v0``
(docs/model.md, section 12).
"""

from __future__ import annotations

__version__ = "0.2.0.dev0"

__all__ = ["__version__"]


def _register_gymnasium() -> None:
    """One id for both: ``gymnasium.make`` gives the single env, ``gymnasium.make_vec`` the
    native vector env (its default vectorization mode once a vector entry point exists)."""
    import gymnasium

    if "uavtl/UAVPath-v0" not in gymnasium.registry:
        gymnasium.register(
            id="uavtl/UAVPath-v0",
            entry_point="uavtl_cli.sim.env:UAVPathEnv",
            vector_entry_point="uavtl_cli.sim.vector_env:UAVPathVectorEnv",
        )


from uavtl_cli.signals import quiet_early_ctrl_c  # noqa: E402 - before the heavy imports

quiet_early_ctrl_c()
_register_gymnasium()
