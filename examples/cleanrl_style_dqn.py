"""DQN in one file, in the style of CleanRL's dqn.py, over the native vector env (64 UAVs).

    python examples/cleanrl_style_dqn.py                 # small_city.yaml, mmWave, 500,000 steps
    python examples/cleanrl_style_dqn.py --tiny          # the same city, 2,560 steps: seconds
    python examples/cleanrl_style_dqn.py --env highrise --band sub6   # a shipped 1 km city

Differences from CleanRL's dqn.py, because of the env: ``gym.make_vec`` builds one vector env
(no per-env thunks); it autoresets in SAME_STEP mode, so the true next observation of a
finished sub-env is ``infos["final_obs"]`` and every transition goes to the buffer; episode
statistics come from ``RecordEpisodeStatistics`` and the constraint cost (failures per episode)
from ``infos["final_info"]``; one epsilon-greedy draw per sub-env; argparse instead of tyro.
"""

from __future__ import annotations

import argparse
import os
import random
import time
from dataclasses import dataclass, fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torch.optim as optim

import uavtl_cli  # noqa: F401  (registers uavtl/UAVPath-v0)
from uavtl_cli.evaluation.rollout import evaluation_starts
from uavtl_cli.sim.vector_env import first_episode_success


@dataclass
class Args:
    exp_name: str = os.path.basename(__file__)[: -len(".py")]
    """the name of this experiment"""
    seed: int = 1
    """seed of the experiment"""
    torch_deterministic: bool = True
    """if toggled, `torch.backends.cudnn.deterministic=False`"""

    # Environment
    scenario: str = str(Path(__file__).with_name("small_city.yaml"))
    """a scenario YAML"""
    env: str = ""
    """a shipped scenario (highrise, ...) instead of --scenario"""
    band: str = "mmwave"
    """the radio band"""
    workdir: str = ""
    """where city maps are cached (default: uavtl-work)"""
    tiny: bool = False
    """2,560 steps and 20 evaluation starts (a smoke run)"""

    # Algorithm specific arguments
    total_timesteps: int = 500_000
    """total timesteps of the experiments (all sub-envs together)"""
    learning_rate: float = 5e-4
    """the learning rate of the optimizer"""
    num_envs: int = 64
    """the number of parallel sub-environments"""
    buffer_size: int = 200_000
    """the replay memory buffer size"""
    gamma: float = 0.99
    """the discount factor gamma"""
    tau: float = 1.0
    """the target network update rate"""
    target_network_frequency: int = 50
    """the iterations (vector steps) it takes to update the target network"""
    batch_size: int = 256
    """the batch size of sample from the reply memory"""
    start_e: float = 1.0
    """the starting epsilon for exploration"""
    end_e: float = 0.05
    """the ending epsilon for exploration"""
    exploration_fraction: float = 0.3
    """the fraction of `total-timesteps` it takes from start-e to go end-e"""
    learning_starts: int = 10_000
    """timestep to start learning"""
    train_frequency: int = 1
    """the iterations (vector steps) between gradient steps"""
    eval_episodes: int = 200
    """evaluation starts for the final greedy-vs-random success"""


def parse_args() -> Args:
    """Every field of Args as a flag (CleanRL uses tyro; argparse needs no extra package)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if isinstance(f.default, bool):
            ap.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default)
        else:
            ap.add_argument(flag, type=type(f.default), default=f.default)
    args = Args(**vars(ap.parse_args()))
    if args.tiny:
        args.total_timesteps, args.learning_starts, args.eval_episodes = 64 * 40, 640, 20
    return args


class ReplayBuffer:
    """A ring buffer of (obs, next_obs, action, reward, terminated) in NumPy arrays."""

    def __init__(self, size: int, obs_dim: int, rng: np.random.Generator):
        self.obs = np.zeros((size, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((size, obs_dim), dtype=np.float32)
        self.actions = np.zeros(size, dtype=np.int64)
        self.rewards = np.zeros(size, dtype=np.float32)
        self.dones = np.zeros(size, dtype=np.float32)
        self.size, self.pos, self.full, self.rng = size, 0, False, rng

    def add(self, obs, next_obs, actions, rewards, terminations) -> None:
        idx = (self.pos + np.arange(len(obs))) % self.size
        self.obs[idx], self.next_obs[idx], self.actions[idx] = obs, next_obs, actions
        self.rewards[idx], self.dones[idx] = rewards, terminations
        self.full = self.full or self.pos + len(obs) >= self.size
        self.pos = (self.pos + len(obs)) % self.size

    def sample(self, batch_size: int):
        idx = self.rng.integers(0, self.size if self.full else self.pos, batch_size)
        return (
            torch.as_tensor(self.obs[idx]),
            torch.as_tensor(self.next_obs[idx]),
            torch.as_tensor(self.actions[idx]).unsqueeze(1),
            torch.as_tensor(self.rewards[idx]),
            torch.as_tensor(self.dones[idx]),
        )


# ALGO LOGIC: initialize agent here:
class QNetwork(nn.Module):
    def __init__(self, envs):
        super().__init__()
        self.network = nn.Sequential(
            nn.Linear(np.array(envs.single_observation_space.shape).prod(), 120),
            nn.ReLU(),
            nn.Linear(120, 84),
            nn.ReLU(),
            nn.Linear(84, envs.single_action_space.n),
        )

    def forward(self, x):
        return self.network(x)


def linear_schedule(start_e: float, end_e: float, duration: int, t: int):
    slope = (end_e - start_e) / duration
    return max(slope * t + start_e, end_e)


if __name__ == "__main__":
    args = parse_args()
    torch.set_num_threads(1)

    # TRY NOT TO MODIFY: seeding (NumPy draws come from rng, not the legacy global generator)
    random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    rng = np.random.default_rng(args.seed)  # exploration and replay sampling

    # env setup
    city = {"env": args.env} if args.env else {"scenario": args.scenario}
    envs = gym.make_vec(
        "uavtl/UAVPath-v0",
        num_envs=args.num_envs,
        vectorization_mode="vector_entry_point",
        band=args.band,
        workdir=args.workdir or None,
        **city,
    )
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    assert isinstance(envs.single_action_space, gym.spaces.Discrete), "only discrete actions"

    q_network = QNetwork(envs)
    optimizer = optim.Adam(q_network.parameters(), lr=args.learning_rate)
    target_network = QNetwork(envs)
    target_network.load_state_dict(q_network.state_dict())

    rb = ReplayBuffer(args.buffer_size, envs.single_observation_space.shape[0], rng)
    start_time = time.time()
    returns, costs, successes = [], [], []

    # TRY NOT TO MODIFY: start the game
    obs, _ = envs.reset(seed=args.seed)
    global_step = 0
    for iteration in range(1, args.total_timesteps // args.num_envs + 1):
        global_step += args.num_envs
        # ALGO LOGIC: put action logic here
        epsilon = linear_schedule(
            args.start_e, args.end_e, args.exploration_fraction * args.total_timesteps, global_step
        )
        with torch.no_grad():
            actions = torch.argmax(q_network(torch.as_tensor(obs)), dim=1).numpy()
        explore = rng.random(args.num_envs) < epsilon
        actions[explore] = rng.integers(0, envs.single_action_space.n, int(explore.sum()))

        # TRY NOT TO MODIFY: execute the game and log data.
        next_obs, rewards, terminations, truncations, infos = envs.step(actions)

        # record episode statistics: return, constraint cost (failures), success
        if "final_info" in infos:
            done = infos["_final_info"]
            returns += infos["episode"]["r"][done].tolist()
            costs += infos["final_info"]["failures_so_far"][done].tolist()
            successes += infos["final_info"]["is_success"][done].tolist()
        if iteration % 500 == 0 and returns:
            print(
                f"global_step={global_step}, episodic_return={np.mean(returns[-200:]):.1f}, "
                f"constraint_cost={np.mean(costs[-200:]):.2f}, "
                f"success={np.mean(successes[-200:]):.2f}, epsilon={epsilon:.2f}, "
                f"SPS={int(global_step / (time.time() - start_time))}"
            )

        # TRY NOT TO MODIFY: save data to reply buffer; handle `final_obs` (SAME_STEP)
        real_next_obs = next_obs.copy()
        done = terminations | truncations
        if done.any():
            real_next_obs[done] = np.stack(infos["final_obs"][done])
        rb.add(obs, real_next_obs, actions, rewards, terminations)

        # TRY NOT TO MODIFY: CRUCIAL step easy to overlook
        obs = next_obs

        # ALGO LOGIC: training.
        if global_step > args.learning_starts:
            if iteration % args.train_frequency == 0:
                b_obs, b_next, b_actions, b_rewards, b_dones = rb.sample(args.batch_size)
                with torch.no_grad():
                    target_max, _ = target_network(b_next).max(dim=1)
                    td_target = b_rewards + args.gamma * target_max * (1 - b_dones)
                old_val = q_network(b_obs).gather(1, b_actions).squeeze()
                loss = F.mse_loss(td_target, old_val)

                # optimize the model
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()

            # update target network
            if iteration % args.target_network_frequency == 0:
                for target_param, q_param in zip(
                    target_network.parameters(), q_network.parameters(), strict=True
                ):
                    target_param.data.copy_(
                        args.tau * q_param.data + (1.0 - args.tau) * target_param.data
                    )

    world = envs.unwrapped.world
    starts = evaluation_starts(world, args.eval_episodes, args.seed)
    with torch.no_grad():
        greedy = first_episode_success(
            lambda o: torch.argmax(q_network(torch.as_tensor(o)), dim=1).numpy(), world, starts
        )
    random_success = first_episode_success(
        lambda o: rng.integers(0, world.n_actions, len(o)), world, starts
    )
    print(
        f"trained {global_step} steps in {time.time() - start_time:.0f} s; success from "
        f"{len(starts)} evaluation starts ({world.env}/{world.band}): greedy DQN {greedy:.3f}, "
        f"random policy {random_success:.3f}"
    )
    envs.close()
