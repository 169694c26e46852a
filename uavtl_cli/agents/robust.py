"""Lyapunov-based robust DDQN (Chow et al. 2018 SDQN; paper section III-C, appendix A).

Networks: Q_C (cost), Q_D (constraint cost), each ``robust.q_hidden`` wide (128-128-64 by
default, the paper's 64-64-32 before 2026-12-22) -> A; a policy pi_hat
(512-256-128-128-64-64-32 -> A, softmax); a target copy of each. The baseline policy pi_B is the
policy's target copy. One training step, as the paper writes it, is in ``robust_update.py``.

Its equations are the plain functions of ``robust_update.py``; this class is their executor: it
draws the batches, runs the networks and, for speed, hands the policy's step to a second
process (``policy_worker.py``) and acts one step ahead (below). The defaults depart from the
paper in three places (docs/training.md has the measurements): ``robust.constraint_discount``
is 1.0, so d's sums and Q_T count the failures undiscounted (the paper's eq. 9);
``robust.failure_cost`` is 1, so Q_C learns c + lambda d (``observe``); and
``robust.cost_trace_cut`` is 0.5, so Q_C's n-step target is cut where the window leaves the
cost-greedy move (``trace_cut.py``).

With ``robust.twin_constraint`` (the default) Q_D is a pair of networks trained on the same
targets, and steps 2-3 use their elementwise maximum: the LP favours actions whose Q_D is too
low, and two estimates err low at the same action less often (TD3's clipped double Q, for a
cost; docs/training.md has the measurements).

Target copies: the policy every 5 episodes, Q_C and Q_D every 25 episodes (the paper's
periods). The policy starts distance-seeking: it is fitted to pi(a|s) ~ exp(-|q'_a - q_F| / T)
before training (``robust.init: distance``; the paper fits the inverse distance, which
``robust.init: paper`` does: ``initial_fits.py``).

Acting ahead: inside an episode the update that a step triggers computes pi_hat(.|s_{t+1})
before its own policy step, and draws the next update's minibatch at its end, so the policy
process can overlap this one. Neither happens at an episode's last step, so target copies,
evaluations and checkpoints (all between episodes) see no batch drawn ahead.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch

from uavtl_cli.agents.base import Agent
from uavtl_cli.agents.cost_prior import FreeSpacePrior
from uavtl_cli.agents.initial_fits import fit_initial_policy
from uavtl_cli.agents.networks import (
    PolicyNetwork,
    QNetwork,
    distillation_loss,
    linear_schedule,
)
from uavtl_cli.agents.policy_process import PolicyProcessMixin
from uavtl_cli.agents.policy_worker import PolicyWorker
from uavtl_cli.agents.replay import Batch
from uavtl_cli.agents.robust_update import (
    bootstrap_targets,
    priorities,
    q_loss,
    safe_policy,
    td_error,
)
from uavtl_cli.agents.safe_policy import stopping_time_value
from uavtl_cli.agents.trace_cut import find_cost_cuts


@dataclass
class Prefetch:
    """A drawn minibatch and what the update needs of it first (see ``draw_batch``)."""

    batch: Batch
    states: torch.Tensor  # s, then s' (2n rows)
    features: torch.Tensor  # the encoded ``states``
    baseline: torch.Tensor | None  # pi_B at s and s'; None while the policy process has it


class RobustDDQN(PolicyProcessMixin, Agent):
    algo = "robust"
    network_names = ("q_c", "q_d", "policy")
    optimizer_names = ("q_opt", "policy_opt")

    def __init__(self, cfg: dict, world, device: str = "cpu"):
        super().__init__(cfg, world, device)
        rc = cfg["robust"]
        self.twin_constraint = bool(rc["twin_constraint"])
        self.failure_cost = float(rc["failure_cost"])
        self.cost_trace_cut = rc["cost_trace_cut"]
        octaves = cfg["position_octaves"]
        self.q_c = QNetwork(self.obs_dim, self.n_actions, rc["q_hidden"], octaves).to(self.device)
        self.q_d = QNetwork(self.obs_dim, self.n_actions, rc["q_hidden"], octaves).to(self.device)
        self.policy = PolicyNetwork(self.obs_dim, self.n_actions, rc["policy_hidden"], octaves).to(
            self.device
        )
        q_params = [*self.q_c.parameters(), *self.q_d.parameters()]
        # fused: one compiled Adam kernel per step, about 3x faster than foreach on CPU
        self.q_opt = torch.optim.Adam(q_params, lr=rc["q_lr"], fused=True)
        self.policy_opt = torch.optim.Adam(self.policy.parameters(), lr=rc["policy_lr"], fused=True)
        self.prior = FreeSpacePrior(world, cfg["discount"])  # Q_C's residual base
        self.q_t0 = float(stopping_time_value(0, world.max_steps, self.constraint_discount()))
        self.slack = 0.0  # eps' of the episode
        self.policy_worker: PolicyWorker | None = None  # started by the first policy update
        self.next_obs: np.ndarray | None = None  # where the UAV acts next, if acting ahead
        self.prefetched: Prefetch | None = None  # the next update's batch, drawn early
        self.act_cache: tuple[np.ndarray, torch.Tensor | None] | None = None
        self.policy_loss = float("nan")  # the latest in-process distillation loss
        if rc["init_steps"] > 0:
            fit_initial_policy(self, rc["init"], rc["init_steps"], rc["init_temperature_m"])
        if self.twin_constraint:
            # Made last, so that a run without it draws every other weight as before.
            self.q_d2 = QNetwork(self.obs_dim, self.n_actions, rc["q_hidden"], octaves).to(
                self.device
            )
            self.network_names = ("q_c", "q_d", "q_d2", "policy")
            self.q_opt.add_param_group({"params": list(self.q_d2.parameters())})
        self.q_c_target = copy.deepcopy(self.q_c)
        self.q_d_target = copy.deepcopy(self.q_d)
        self.policy_target = copy.deepcopy(self.policy)
        if self.twin_constraint:
            self.q_d2_target = copy.deepcopy(self.q_d2)

    # -- the networks as the equations see them -------------------------------------------
    def constraint_q(self, features: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Q_D(s, .) as the constraint sees it: one network, or the larger of the twins (an
        LP that minimises cost under a Q_D bound favours the actions whose Q_D is too low;
        two estimates err low at the same action less often)."""
        q_d = self.q_d_target if target else self.q_d
        q = q_d.head(features)
        if self.twin_constraint:
            q_d2 = self.q_d2_target if target else self.q_d2
            q = torch.maximum(q, q_d2.head(features))
        return q

    def constraint_discount(self) -> float:
        """alpha_d of the failures: ``robust.constraint_discount``, or the cost's alpha where
        it is null."""
        gamma_d = self.cfg["robust"]["constraint_discount"]
        return self.cfg["discount"] if gamma_d is None else gamma_d

    def cost_prior(self, obs: torch.Tensor) -> torch.Tensor | float:
        """The residual part of Q_C: the free-space cost-to-go when ``q_c_residual``, else 0."""
        if not self.cfg["robust"]["q_c_residual"]:
            return 0.0
        cost = self.prior.cost_at(obs.detach().cpu().numpy().astype(np.float64))
        return torch.as_tensor(cost, dtype=obs.dtype, device=obs.device)

    def cost_q(
        self, obs: torch.Tensor, target: bool = False, prior=None, features=None
    ) -> torch.Tensor:
        """Q_C(s, .): the network plus ``cost_prior`` (the network then learns only the
        correction that the failure regions and detours cause). Pass ``prior`` to reuse it and
        ``features`` (the encoded ``obs``) to skip the encoding."""
        net = self.q_c_target if target else self.q_c
        q = net(obs) if features is None else net.head(features)
        return q + (self.cost_prior(obs) if prior is None else prior)

    def cost_values(self, obs: np.ndarray) -> torch.Tensor:
        """Q_C(s, .) of the online network at observations, without gradients."""
        with torch.no_grad():
            return self.cost_q(self.tensor(obs))

    def target_cost_of(self, obs: np.ndarray, action: np.ndarray) -> torch.Tensor:
        """Q_C^-(s, a) of the target network at observations, for the given moves (the value
        half of a double-Q bootstrap), without gradients."""
        with torch.no_grad():
            q = self.cost_q(self.tensor(obs), target=True)
        return q.gather(1, torch.as_tensor(action, device=self.device)[:, None])[:, 0]

    def cut_cost_targets(self, b: Batch, y_c: torch.Tensor) -> torch.Tensor:
        """``y_c`` with the rows whose window left the cost-greedy policy cut there
        (``robust.cost_trace_cut``; uavtl_cli/agents/trace_cut.py)."""
        gamma = self.cfg["discount"]
        cut = find_cost_cuts(
            self.replay.continuations(b.idx), self.cost_values, self.cost_trace_cut, gamma
        )
        if cut.rows.size == 0:
            return y_c
        value = self.target_cost_of(cut.obs, cut.action)
        y_c = y_c.clone()
        rows = torch.as_tensor(cut.rows, device=self.device)
        y_c[rows] = self.tensor(cut.cost) + self.tensor(gamma**cut.steps) * value
        return y_c

    # -- acting --------------------------------------------------------------------------
    def begin_episode(self, obs: np.ndarray) -> None:
        self.slack = float(self.start_slack(self.baseline_failures(self.tensor(obs[None])))[0])

    def baseline_failures(self, s0: torch.Tensor) -> torch.Tensor:
        """pi_B(.|s0)^T Q_D(s0, .) per start (float64): the failures the constraint expects of
        the baseline policy, as eps' sees them (the larger twin)."""
        with torch.no_grad():
            q_d = self.constraint_q(self.q_d.encode(s0))
            return (self.policy_target.probs(s0) * q_d).sum(1).double()

    def start_slack(self, d0: torch.Tensor) -> torch.Tensor:
        """eps' = (d_th - pi_B(.|s0)^T Q_D(s0, .)) / Q_T(0) per start (``d0`` is the second
        term): the slack the Lyapunov constraint leaves the episode."""
        return (self.world.failure_budget - d0) / self.q_t0

    def episode_slack(self) -> float:
        return self.slack

    def explore(self, obs: np.ndarray, step: int) -> int:
        probs = self.cached_probs(obs)
        if probs is None:
            self.settle()  # the policy process's step must be done before its weights are read
            with torch.no_grad():
                probs = self.policy.probs(self.tensor(obs[None]))
        p = probs[0].cpu().numpy().astype(np.float64)
        return int(self.rng.choice(self.n_actions, p=p / p.sum()))

    def observe(
        self, obs, action, cost, constraint, reward, next_obs, terminated, truncated, store=True
    ):
        # the update this step triggers acts ahead at next_obs and draws the next batch early,
        # unless the episode ends here (target copies, evaluations and checkpoints come first)
        ahead = not (terminated or truncated)
        self.next_obs = np.array(next_obs, np.float32) if ahead else None
        cost = cost + self.failure_cost * constraint  # Q_C prices the failures too (lambda)
        return super().observe(
            obs, action, cost, constraint, reward, next_obs, terminated, truncated, store
        )

    def greedy_scores(self, obs: torch.Tensor) -> torch.Tensor:
        self.settle()
        return self.policy(obs)

    # -- learning ------------------------------------------------------------------------
    def draw_batch(self) -> Prefetch:
        """A prioritised minibatch, encoded once for every network (s, then s'), and pi_B on
        it: computed here, or started in the policy process."""
        b = self.replay.sample(self.cfg["batch_size"], self.rng, self.beta())
        states = self.tensor(np.concatenate([b.obs, b.next_obs]))
        with torch.no_grad():
            feat = self.q_c.encode(states)
            worker = self._policy_worker(feat)
            if worker is not None:  # pi_B and the policy's forward run in the other process
                worker.begin(feat, len(b.idx))
                pi_b = None
            else:
                pi_b = self.policy_target.head_probs(feat).double()  # at s and s'
        return Prefetch(b, states, feat, pi_b)

    def learn(self) -> dict:
        pre, self.prefetched = self.prefetched, None
        if pre is None:
            pre = self.draw_batch()
        b, states, feat, pi_b = pre.batch, pre.states, pre.features, pre.baseline
        worker = self.policy_worker if pi_b is None else None
        n = len(b.idx)
        act = torch.as_tensor(b.action, device=self.device)
        slack = self.tensor(b.slack).double()
        keep_cost = self.tensor(b.discount * (1.0 - b.done))
        keep_constraint = self.tensor(b.discount_d * (1.0 - b.done))
        f_obs, f_next = feat[:n], feat[n:]
        with torch.no_grad():
            prior = self.cost_prior(states)  # free-space part of Q_C, shared by every Q_C call
            prior_next = prior[n:] if torch.is_tensor(prior) else 0
        # The online networks at s (trained) and s' (choosing pi*(.|s')) in one forward pass.
        q_c_both = self.cost_q(states, prior=prior, features=feat)
        q_d_both = self.q_d.head(feat)
        if self.twin_constraint:
            q_d2_obs = self.q_d2.head(f_obs)
            with torch.no_grad():
                q_d_lp = torch.maximum(q_d_both, self.q_d2.head(feat))
        else:
            q_d_lp = q_d_both
        with torch.no_grad():
            if worker is not None:
                pi_b = worker.baseline_probs().double()
            # One batched solve gives both safe policies: pi*(.|s) from the pre-update Q values
            # is the distillation target, pi*(.|s') the bootstrap policy.
            pi_star = safe_policy(
                q_c_both.detach(), q_d_lp.detach(), pi_b, torch.cat([slack, slack])
            )
            target_pi, pi_next = pi_star[:n], pi_star[n:].float()
            q_c_next_target = self.cost_q(
                states[n:], target=True, prior=prior_next, features=f_next
            )
            y_c, y_d = bootstrap_targets(
                self.tensor(b.cost),
                self.tensor(b.constraint),
                keep_cost,
                keep_constraint,
                pi_next,
                q_c_next_target,
                self.constraint_q(f_next, target=True),
            )
            if self.cost_trace_cut is not None:
                y_c = self.cut_cost_targets(b, y_c)
        delta_c = td_error(y_c, q_c_both[:n], act)
        deltas_d = (td_error(y_d, q_d_both[:n], act),)
        if self.twin_constraint:
            deltas_d += (td_error(y_d, q_d2_obs, act),)
        loss = q_loss(self.tensor(b.weight), delta_c, deltas_d)
        self._step_policy(target_pi, f_obs, worker)
        self._anneal_lr(self.q_opt, "q_lr")
        self.q_opt.zero_grad()
        loss.backward()
        self.q_opt.step()
        self.replay.update_td(b.idx, priorities(delta_c, deltas_d).cpu().numpy())
        if self.next_obs is not None and self.cfg["train_every"] == 1:
            # the episode goes on and the next step learns: draw its batch now (the policy
            # process starts on it as soon as this step is done)
            self.prefetched = self.draw_batch()
        return {"q_loss": loss.item()}

    def _step_policy(
        self, target_pi: torch.Tensor, f_obs: torch.Tensor, worker: PolicyWorker | None
    ) -> None:
        """Distil pi*(.|s) into pi_hat (here, or in the policy process). The next action's
        distribution comes from the weights before this step, so that the policy process can
        hand it over and step while this process goes on."""
        act_obs = self.tensor(self.next_obs[None]) if self.next_obs is not None else None
        self._anneal_lr(self.policy_opt, "policy_lr")
        if worker is not None:
            worker.finish(target_pi.float(), self.policy_opt.param_groups[0]["lr"], act_obs)
            if act_obs is not None:
                self.act_cache = (self.next_obs, None)  # the worker holds the probabilities
            return
        if act_obs is not None:
            with torch.no_grad():
                self.act_cache = (self.next_obs, self.policy.probs(act_obs))
        policy_loss = distillation_loss(target_pi.float(), self.policy.head_log_probs(f_obs))
        self.policy_opt.zero_grad()
        policy_loss.backward()
        self.policy_opt.step()
        self.policy_loss = policy_loss.item()

    def _anneal_lr(self, optimizer: torch.optim.Optimizer, key: str) -> None:
        """Set ``key``'s learning rate for this update: constant where ``key + "_end"`` is
        null, else annealed linearly from ``key`` to it over the run."""
        rc = self.cfg["robust"]
        end = rc[f"{key}_end"]
        if end is None:
            return
        lr = linear_schedule(rc[key], end, 1.0, self.progress())
        for group in optimizer.param_groups:
            group["lr"] = lr

    def end_episode(self) -> None:
        super().end_episode()
        self.settle()  # the weights at rest for the target copies (and whatever comes next)
        self.act_cache = self.prefetched = None  # drawn only while an episode goes on
        rc = self.cfg["robust"]
        if self.episode % rc["policy_target_every"] == 0:
            self.policy_target.load_state_dict(self.policy.state_dict())
        if self.episode % rc["q_target_every"] == 0:
            self.q_c_target.load_state_dict(self.q_c.state_dict())
            self.q_d_target.load_state_dict(self.q_d.state_dict())
            if self.twin_constraint:
                self.q_d2_target.load_state_dict(self.q_d2.state_dict())

    def extra_counters(self) -> dict:
        return {"slack": self.slack}

    def load_extra_counters(self, counters: dict) -> None:
        self.slack = float(counters["slack"])
