"""Dueling double DQN benchmark (paper appendix B; Wang et al. 2016, van Hasselt et al. 2016).
The update's equations are the functions of ``dueling_update.py``.

Unconstrained: reward r = -(c + lambda_d d). Q = V + A - mean_a A per sample; n-step double-Q
targets y = r_{n:n+N1} + alpha^k Q^-(s', argmax_a Q(s', a)) with no bootstrap at the goal;
prioritised replay with window priorities; epsilon-greedy exploration decaying linearly, and
optionally Gaussian parameter-space noise: each episode acts with a copy of the network whose
weights carry N(0, std^2) noise (the paper's N(0, 0.1) at mmWave), and optionally Boltzmann
draws softmax(Q / tau) in place of the argmax, annealed to the argmax (a learner started from a
teacher's Q explores near the teacher's choices instead of flying only its routes).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from scipy.special import softmax

from uavtl_cli.agents.base import Agent
from uavtl_cli.agents.dueling_update import double_q_target, priorities, td_loss
from uavtl_cli.agents.networks import DuelingQNetwork, linear_schedule, perturbed_copy


class DuelingDDQN(Agent):
    algo = "dueling"
    network_names = ("q",)
    optimizer_names = ("opt",)

    def __init__(self, cfg: dict, world, device: str = "cpu"):
        super().__init__(cfg, world, device)
        dc = cfg["dueling"]
        self.q = DuelingQNetwork(
            self.obs_dim, self.n_actions, dc["hidden"], cfg["position_octaves"]
        ).to(self.device)
        self.q_target = copy.deepcopy(self.q)
        self.opt = torch.optim.Adam(self.q.parameters(), lr=dc["lr"], fused=True)
        self.actor = self.q

    def epsilon(self) -> float:
        dc = self.cfg["dueling"]
        return linear_schedule(
            dc["epsilon_start"], dc["epsilon_end"], dc["epsilon_fraction"], self.progress()
        )

    def begin_episode(self, obs: np.ndarray) -> None:
        std = self.cfg["dueling"]["param_noise_std"]
        self.actor = perturbed_copy(self.q, std, self.torch_gen) if std > 0 else self.q

    def explore_temperature(self) -> float:
        """tau of this episode: dueling.explore_temperature annealed linearly to 0 (argmax) over
        dueling.explore_temperature_fraction of the run, by default the epsilon schedule's
        share."""
        dc = self.cfg["dueling"]
        tau = dc["explore_temperature"]
        fraction = dc["explore_temperature_fraction"]
        if fraction is None:
            fraction = dc["epsilon_fraction"]
        return linear_schedule(tau, 0.0, fraction, self.progress())

    def explore(self, obs: np.ndarray, step: int) -> int:
        if self.rng.random() < self.epsilon():
            return int(self.rng.integers(self.n_actions))
        with torch.no_grad():
            q = self.actor(self.tensor(obs[None]))[0]
        tau = self.explore_temperature()
        if tau <= 0:
            return int(q.argmax().item())
        return int(self.rng.choice(self.n_actions, p=softmax(q.double().cpu().numpy() / tau)))

    def greedy_scores(self, obs: torch.Tensor) -> torch.Tensor:
        return self.q(obs)

    def learn(self) -> dict:
        b = self.replay.sample(self.cfg["batch_size"], self.rng, self.beta())
        obs, nxt = self.tensor(b.obs), self.tensor(b.next_obs)
        act = torch.as_tensor(b.action, device=self.device)
        with torch.no_grad():
            keep = self.tensor(b.discount * (1.0 - b.done))
            y = double_q_target(self.tensor(b.reward), keep, self.q(nxt), self.q_target(nxt))
        q = self.q(obs).gather(1, act[:, None])[:, 0]
        loss = td_loss(q, y, self.tensor(b.weight), self.cfg["dueling"]["loss"])
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        self.replay.update_td(b.idx, priorities(q, y).cpu().numpy())
        return {"q_loss": loss.item()}

    def end_episode(self) -> None:
        super().end_episode()
        if self.episode % self.cfg["dueling"]["target_every"] == 0:
            self.q_target.load_state_dict(self.q.state_dict())
