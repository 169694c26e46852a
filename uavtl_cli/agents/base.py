"""What both agents share: seeding, the replay, schedules, acting as a Policy, checkpoint state.

An agent sees observations (normalised positions), the per-step cost c, constraint cost d and
reward, and the step index; never the maps. The training loop (``training/loop.py``) drives it
through ``begin_episode`` / ``explore`` / ``observe`` / ``end_episode``.
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
import torch

from uavtl_cli.agents.networks import linear_schedule
from uavtl_cli.agents.replay import NStepPrioritizedReplay
from uavtl_cli.policies.base import Policy
from uavtl_cli.seeding import rng_for


class Agent(Policy):
    """Base class: subclasses define the networks, ``explore``, ``learn`` and greedy ``q``."""

    algo = "agent"
    network_names: tuple[str, ...] = ()  # modules saved and transferred (weights + noise)
    optimizer_names: tuple[str, ...] = ()

    def __init__(self, cfg: dict, world, device: str = "cpu"):
        self.cfg = cfg
        self.world = world
        self.device = torch.device(device)
        self.n_actions = world.n_actions
        self.obs_dim = 2  # the normalised position
        self.rng = rng_for(cfg["seed"], f"agent.{self.algo}")
        self.torch_gen = torch.Generator().manual_seed(int(self.rng.integers(2**62)))
        torch.manual_seed(int(self.rng.integers(2**62)))  # layer initialisation
        algo_cfg = cfg[self.algo]
        self.replay = NStepPrioritizedReplay(
            algo_cfg["replay_size"],
            self.obs_dim,
            cfg["n_step"],
            cfg["discount"],
            eta=cfg["priority_eta"],
            priority_exponent=cfg["priority_exponent"],
            constraint_discount=self.constraint_discount(),
        )
        self.episode = 0  # episodes finished
        self.global_step = 0
        self.updates = 0
        self.name = self.algo

    def constraint_discount(self) -> float:
        """The discount of the constraint cost d (the robust agent may count failures)."""
        return self.cfg["discount"]

    # -- training interface --------------------------------------------------------------
    def progress(self) -> float:
        return self.episode / max(1, self.cfg["episodes"])

    def beta(self) -> float:
        cfg = self.cfg
        return linear_schedule(
            cfg["priority_beta_start"], cfg["priority_beta_end"], 1.0, self.progress()
        )

    def begin_episode(self, obs: np.ndarray) -> None:  # noqa: B027
        """Called after reset with the start observation."""

    @abstractmethod
    def explore(self, obs: np.ndarray, step: int) -> int:
        """The behaviour action at a training step."""

    def observe(
        self, obs, action, cost, constraint, reward, next_obs, terminated, truncated, store=True
    ) -> dict:
        """Store the step and, when due, learn. Returns training statistics (may be empty).
        ``store=False``: no transition starts from this step (see the replay's ``add_step``)."""
        self.replay.add_step(
            obs,
            action,
            cost,
            constraint,
            reward,
            next_obs,
            terminated,
            truncated,
            self.episode_slack(),
            self.episode,
            store,
        )
        self.global_step += 1
        if (
            self.replay.size >= self.cfg["learning_starts"]
            and self.global_step % self.cfg["train_every"] == 0
        ):
            self.updates += 1
            return self.learn()
        return {}

    def episode_slack(self) -> float:
        """The episode's Lyapunov slack eps' (robust agent); 0 otherwise."""
        return 0.0

    def end_episode(self) -> None:
        self.episode += 1

    @abstractmethod
    def learn(self) -> dict:
        """One gradient update from a prioritised minibatch."""

    def tensor(self, x) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x), dtype=torch.float32, device=self.device)

    # -- Policy interface (greedy evaluation) --------------------------------------------
    @abstractmethod
    def greedy_scores(self, obs: torch.Tensor) -> torch.Tensor:
        """Per-action scores whose argmax is the greedy action."""

    def reset(self, world, starts: np.ndarray, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: np.ndarray, batch=None) -> np.ndarray:
        """Greedy actions for a batch of UAVs."""
        return self.greedy_actions(np.asarray(obs, dtype=np.float32))

    def greedy_actions(self, features: np.ndarray) -> np.ndarray:
        """argmax of ``greedy_scores`` on (n, 2) normalised positions."""
        with torch.no_grad():
            return self.greedy_scores(self.tensor(features)).argmax(dim=1).cpu().numpy()

    # -- checkpoint state ----------------------------------------------------------------
    def modules(self) -> dict[str, torch.nn.Module]:
        return {n: getattr(self, n) for n in self.network_names + self.target_names()}

    def target_names(self) -> tuple[str, ...]:
        return tuple(f"{n}_target" for n in self.network_names if hasattr(self, f"{n}_target"))

    def state_dict(self) -> dict:
        """Everything needed to continue exactly: networks, targets, optimisers, replay,
        counters and every random state (tensors and plain values only)."""
        return {
            "modules": {n: m.state_dict() for n, m in self.modules().items()},
            "optimizers": {n: getattr(self, n).state_dict() for n in self.optimizer_names},
            "replay": _to_tensors(self.replay.state_dict()),
            "counters": {
                "episode": self.episode,
                "global_step": self.global_step,
                "updates": self.updates,
                **self.extra_counters(),
            },
            "rng": {
                "numpy": self.rng.bit_generator.state,
                "torch_gen": self.torch_gen.get_state(),
                "torch_global": torch.get_rng_state(),
            },
        }

    def extra_counters(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        for n, m in self.modules().items():
            m.load_state_dict(state["modules"][n])
        for n in self.optimizer_names:
            getattr(self, n).load_state_dict(state["optimizers"][n])
        self.replay.load_state_dict(_to_numpy(state["replay"]))
        c = state["counters"]
        self.episode, self.global_step, self.updates = c["episode"], c["global_step"], c["updates"]
        self.load_extra_counters(c)
        self.rng.bit_generator.state = state["rng"]["numpy"]
        self.torch_gen.set_state(state["rng"]["torch_gen"])
        torch.set_rng_state(state["rng"]["torch_global"])

    def load_extra_counters(self, counters: dict) -> None:  # noqa: B027
        pass

    def close(self) -> None:  # noqa: B027
        """Release what the agent started (the robust agent's policy process)."""


def _to_tensors(obj):
    """numpy arrays -> tensors, recursively (checkpoints load with weights_only=True)."""
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(obj))
    if isinstance(obj, dict):
        return {k: _to_tensors(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_to_tensors(v) for v in obj]
    return obj


def _to_numpy(obj):
    if isinstance(obj, torch.Tensor):
        return obj.numpy()
    if isinstance(obj, dict):
        return {k: _to_numpy(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_to_numpy(v) for v in obj]
    return obj
