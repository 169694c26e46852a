"""The advised learner (docs/model.md, section 10; paper section IV): teacher advice in unknown
states.

In a state whose nearest remembered state is farther than Theta, the teacher acts (greedily,
as it was trained) and the state joins the known-space memory C; in a known state the learner
acts (its own exploration) and trains. Every transition enters the learner's replay unless
``teacher_transitions`` is off, in which case only the learner's own decisions start one. C is
prefilled with the states of N teacher episodes in the teacher's own domain (sub6), so the
learner acts from the start wherever the teacher has flown. With ``advice_episodes`` set, the
teacher advises in the first that many episodes only and the learner acts everywhere after
(an option beyond the paper, which advises throughout; docs/transfer.md).
"""

from __future__ import annotations

import numpy as np
import torch

from uavtl_cli.agents.base import Agent, _to_numpy, _to_tensors
from uavtl_cli.evaluation.rollout import rollout
from uavtl_cli.seeding import rng_for
from uavtl_cli.sim.world import World, sample_starts
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir
from uavtl_cli.transfer.defaults import DEFAULT_TRANSFER, resolve_policy_temperature
from uavtl_cli.transfer.memory import KnownSpaceMemory
from uavtl_cli.transfer.weights import transfer_weights


def teacher_states(teacher: Agent, world: World, episodes: int, seed: int) -> np.ndarray:
    """The states (positions [m]) where the greedy teacher acted in ``episodes`` episodes of
    its own domain, in visiting order (episode-major)."""
    starts = sample_starts(world, episodes, rng_for(seed, "transfer.prefill"))
    trajectory: list[np.ndarray] = []
    out = rollout(teacher, world, starts, seed, trajectory=trajectory)
    path = np.stack(trajectory)  # (T + 1, n, 2)
    return np.concatenate([path[: out.steps[i], i] for i in range(len(starts))])


class AdvisedTrainer(Trainer):
    """``Trainer`` whose learner is advised by a teacher in unknown states."""

    def __init__(
        self,
        run: RunDir,
        tcfg: dict,
        world: World,
        eval_cfg: dict,
        device: str = "cpu",
        *,
        teacher: Agent,
        teacher_world: World,
        topts: dict,
    ):
        self.teacher, self.teacher_world = teacher, teacher_world
        self.topts = {**DEFAULT_TRANSFER, **topts}
        self.topts["policy_temperature"] = resolve_policy_temperature(
            self.topts["policy_temperature"], teacher.algo, bool(self.topts["weights"])
        )
        super().__init__(run, tcfg, world, eval_cfg, device)
        if self.topts["weights"]:
            gen = torch.Generator().manual_seed(
                int(rng_for(tcfg["seed"], "transfer.noise").integers(2**62))
            )
            transfer_weights(
                teacher,
                self.agent,
                self.topts["noise_std"],
                gen,
                self.topts["policy_temperature"],
            )
        self.memory = KnownSpaceMemory(self.topts["memory_capacity"], self.topts["theta_m"])
        self.prefilled = 0
        if self.topts["advice"] and self.topts["prefill"]:
            states = teacher_states(
                teacher, teacher_world, self.topts["prefill_episodes"], tcfg["seed"]
            )
            for pos in states:  # every visited state, as the paper's ~9000 transitions
                self.memory.add(pos)
            self.prefilled = len(states)

    def advising(self) -> bool:
        """Whether the teacher may act in this episode (``agent.episode``: episodes done)."""
        until = self.topts.get("advice_episodes")
        return bool(self.topts["advice"]) and (until is None or self.agent.episode < until)

    def choose_action(self, obs: np.ndarray, step: int) -> tuple[int, bool]:
        if not self.advising():
            return self.agent.explore(obs, step), False
        pos = obs[:2].astype(np.float64) * self.world.area_m  # (a clock may follow)
        if self.memory.is_known(pos):
            return self.agent.explore(obs, step), False
        self.memory.add(pos)
        return int(self.teacher.greedy_actions(obs[None])[0]), True

    def store_transition(self, by_teacher: bool) -> bool:
        return self.topts["teacher_transitions"] or not by_teacher

    def extra_state(self) -> dict:
        return {"memory": _to_tensors(self.memory.state_dict())}

    def load_extra_state(self, extra: dict) -> None:
        if "memory" in extra:
            self.memory.load_state_dict(_to_numpy(extra["memory"]))
