"""The robust agent's executor side: its policy step in a second process (``policy_worker.py``).

Speed only: the process runs pi_B, the distillation forward, backward and Adam step beside the
parent's Q update, and hands over the next action's probabilities computed ahead; the weights,
logs and checkpoints are the same bit for bit. The agent (``robust.py``) calls these where it
reads the policy or its optimiser.
"""

from __future__ import annotations

import numpy as np
import torch

from uavtl_cli.agents.policy_worker import PolicyProcessError, PolicyWorker, wants_policy_process


class PolicyProcessMixin:
    """What ``RobustDDQN`` needs to run its policy step in another process."""

    policy_worker: PolicyWorker | None
    act_cache: tuple[np.ndarray, torch.Tensor | None] | None

    def cached_probs(self, obs: np.ndarray) -> torch.Tensor | None:
        """pi_hat(.|obs) as the latest update computed it ahead, before its policy step (so
        the policy process can act and step at once), if that update was told this state."""
        cache, self.act_cache = self.act_cache, None
        if cache is None or not np.array_equal(cache[0], obs):
            return None
        if cache[1] is not None:
            return cache[1]
        return self.policy_worker.act_probs() if self.policy_worker is not None else None

    def settle(self) -> None:
        """Let the policy process finish what it was asked (no-op without one)."""
        if self.policy_worker is not None:
            self.policy_worker.settle()

    def latest_policy_loss(self) -> float:
        """The distillation loss of the latest update (waits for the policy process)."""
        if self.policy_worker is not None:
            return self.policy_worker.result()
        return self.policy_loss

    def wants_policy_process(self) -> bool:
        """Whether this run's policy step gets its own process (see policy_worker.py)."""
        return wants_policy_process(self.cfg, self.device)

    def _policy_worker(self, features: torch.Tensor) -> PolicyWorker | None:
        """The policy process for an update on ``features`` (s and s'), started on first use."""
        if self.policy_worker is None and self.wants_policy_process():
            rc = self.cfg["robust"]
            spec = (self.obs_dim, self.n_actions, rc["policy_hidden"], self.cfg["position_octaves"])
            self.policy_worker = PolicyWorker(
                self.policy,
                self.policy_target,
                spec,
                self.policy_opt,
                max(2 * self.cfg["batch_size"], features.shape[0]),
                features.shape[1],
                self.n_actions,
                self.obs_dim,
            )
        return self.policy_worker

    def state_dict(self) -> dict:
        if self.policy_worker is not None:  # the child holds the policy's Adam state
            self.policy_opt.load_state_dict(self.policy_worker.optimizer_state())
        return super().state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.settle()  # no step of the policy process may write the weights under the load
        self.act_cache = self.prefetched = None  # drawn from the weights being replaced
        super().load_state_dict(state)
        if self.policy_worker is not None:
            self.policy_worker.load_optimizer_state(self.policy_opt.state_dict())

    def close(self) -> None:
        """Stop the policy process, keeping its Adam state here (a later update starts a new
        one from it)."""
        self.act_cache = self.prefetched = None  # both may refer to the child's buffers
        if self.policy_worker is None:
            return
        try:
            self.policy_opt.load_state_dict(self.policy_worker.optimizer_state())
        except PolicyProcessError:
            pass  # the child died (the run reports it); its state goes with it
        finally:
            self.policy_worker.close()
            self.policy_worker = None
