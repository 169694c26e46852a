"""The training loop: episodes, per-episode logs, periodic evaluation, checkpoints, resume.

A run is a pure function of its resolved config (scenario + training) and its folder: killed at
any point and resumed, it reaches the same weights and logs as an uninterrupted run on CPU. The
checkpoint holds the agent's whole state (networks, targets, optimisers, replay, counters, RNG
states) and the loop's (the start generator, wall time); logs are cut back to the checkpoint's
episode on resume, so no episode is lost or logged twice.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
import torch

from uavtl_cli.config.migrate import CHECKPOINT_FORMAT, migrate_checkpoint
from uavtl_cli.errors import BadInputError
from uavtl_cli.evaluation.metrics import evaluation_row
from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.io import atomic_path, atomic_write_text
from uavtl_cli.policies.oracle import oracle_steps
from uavtl_cli.seeding import rng_for
from uavtl_cli.signals import raise_if_interrupted
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.sim.world import World, sample_far_starts, sample_starts
from uavtl_cli.training.curriculum import resolve_long_starts
from uavtl_cli.training.logs import (
    EPISODE_COLUMNS,
    EVAL_COLUMNS,
    SELECT_COLUMNS,
    CsvLog,
    check_logs_reach,
    logged_episodes,
    truncate_csv,
)
from uavtl_cli.training.runs import RunDir

# what loading a checkpoint of another agent (algorithm, architecture) into this one raises
STATE_MISMATCH = (KeyError, ValueError, TypeError, RuntimeError, AttributeError)


def make_agent(tcfg: dict, world: World, device: str):
    if tcfg["algo"] == "robust":
        from uavtl_cli.agents.robust import RobustDDQN

        return RobustDDQN(tcfg, world, device)
    from uavtl_cli.agents.dueling import DuelingDDQN

    return DuelingDDQN(tcfg, world, device)


def save_checkpoint(path: Path, state: dict) -> None:
    """torch.save atomically (``io.atomic_path``: never a partial checkpoint)."""
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def load_checkpoint(path: Path) -> dict:
    """Load with ``weights_only=True``; a damaged file is a one-line error."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for a bad file
        raise BadInputError(
            f"{path}: damaged or unreadable checkpoint ({type(exc).__name__})"
        ) from None
    if not isinstance(state, dict) or state.get("format") not in range(1, CHECKPOINT_FORMAT + 1):
        raise BadInputError(f"{path}: not a uavtl checkpoint (format {CHECKPOINT_FORMAT})")
    return migrate_checkpoint(state)


def load_modules(agent, state: dict) -> None:
    """Networks (and targets) from a checkpoint: the full ``latest.pt`` or ``best.pt``."""
    modules = state["modules"] if "modules" in state else state["agent"]["modules"]
    for n, m in agent.modules().items():
        m.load_state_dict(modules[n])


class Trainer:
    """Runs one training run in ``run`` on ``world`` (sub6 teacher or mmWave learner)."""

    def __init__(self, run: RunDir, tcfg: dict, world: World, eval_cfg: dict, device: str = "cpu"):
        # a library caller's config may leave the curriculum to the defaults (null)
        tcfg = resolve_long_starts(tcfg, world)
        self.run, self.cfg, self.world, self.device = run, tcfg, world, device
        self.eval_cfg = eval_cfg  # the scenario's evaluation section: fixed-start seed
        # One run is one process: Numba's parallel regions (the oracle) run on this thread, so no
        # idle worker pool spins against the other runs of a sweep (that made two concurrent
        # runs 20x slower: 145 ms instead of 7.5 ms per step, docs/performance.md).
        numba.set_num_threads(1)
        # Torch's threads only after Numba's: Numba's OpenMP layer shares the OpenMP runtime
        # with torch, and launching it (numba.set_num_threads does) after torch's runtime has
        # started (any elementwise op; building a transfer's teacher does it) resets torch's
        # count to all cores. Set the other way round, a transfer learner ran torch on 2
        # threads, one of them starved by the other runs, and took 240 ms per update.
        torch.set_num_threads(tcfg["torch_threads"])
        # Adam's second moments decay into denormal floats, which run ~10x slower on x86.
        torch.set_flush_denormal(True)
        self.agent = make_agent(tcfg, world, device)
        self.starts_rng = rng_for(tcfg["seed"], "train.starts")
        self.wall_s = 0.0
        ev = self.eval_settings()
        self.eval_starts = evaluation_starts(world, ev["episodes"], ev["seed"])[
            : tcfg["eval_starts"]
        ]
        self.eval_oracle = oracle_steps(world, self.eval_starts)
        # Model selection (Stable-Baselines3's EvalCallback practice) on starts of their own
        # stream, so the final evaluation of the kept weights on the standard starts is
        # unbiased.
        n_select = tcfg["select_starts"]
        self.select_starts = (
            sample_starts(
                world, n_select, rng_for(ev["seed"], f"select.starts.{world.env}.{world.band}")
            )
            if n_select
            else None
        )
        self.best = {"score": -1.0, "episode": -1}

    def eval_settings(self) -> dict:
        return self.eval_cfg

    # -- checkpointing ---------------------------------------------------------------------
    def state(self) -> dict:
        return {
            "format": CHECKPOINT_FORMAT,
            "agent": self.agent.state_dict(),
            "loop": {
                "starts_rng": self.starts_rng.bit_generator.state,
                "wall_s": self.wall_s,
                "best_score": self.best["score"],
                "best_episode": self.best["episode"],
            },
            "extra": self.extra_state(),
        }

    def extra_state(self) -> dict:
        return {}

    def load_extra_state(self, extra: dict) -> None:  # noqa: B027
        pass

    def restore(self) -> int:
        """Load the checkpoint if any; cut the logs back to it. Returns episodes done."""
        done = 0
        if self.run.checkpoint.is_file():
            state = load_checkpoint(self.run.checkpoint)
            try:
                self.agent.load_state_dict(state["agent"])
                self.starts_rng.bit_generator.state = state["loop"]["starts_rng"]
                self.wall_s = float(state["loop"]["wall_s"])
                self.best = {
                    "score": float(state["loop"]["best_score"]),
                    "episode": int(state["loop"]["best_episode"]),
                }
                self.load_extra_state(state["extra"])
            except STATE_MISMATCH as exc:
                raise BadInputError(
                    f"{self.run.checkpoint}: does not fit this run's agent ({type(exc).__name__})"
                ) from None
            done = self.agent.episode
            check_logs_reach(self.run, done)
        else:
            logged = logged_episodes(self.run.episodes_csv)
            # the first checkpoint follows episode checkpoint_every - 1's row: with more rows
            # it was written and is gone, and restarting would drop the history
            if logged > self.cfg["checkpoint_every"] or self.run.final_eval.is_file():
                raise BadInputError(
                    f"run '{self.run.name}': {self.run.checkpoint} is missing but its logs hold "
                    f"{logged} episodes; cannot resume (use --force to train it again)"
                )
        truncate_csv(self.run.episodes_csv, EPISODE_COLUMNS, done - 1)
        truncate_csv(self.run.evals_csv, EVAL_COLUMNS, done if done else -1)
        truncate_csv(self.run.select_csv, SELECT_COLUMNS, done if done else -1)
        if done == 0:
            self.run.best_checkpoint.unlink(missing_ok=True)
        return done

    # -- evaluation ------------------------------------------------------------------------
    def evaluate(self, starts: np.ndarray, oracle: np.ndarray) -> dict:
        """Greedy rollouts of the agent from ``starts``: one evaluation ROW."""
        eps = rollout(self.agent, self.world, starts, self.eval_settings()["seed"])
        w = self.world
        return evaluation_row(
            self.agent.algo, self.run.name, w.env, w.band, w.failure_budget, eps, oracle
        )

    def periodic_eval(self, episode: int) -> dict:
        row = self.evaluate(self.eval_starts, self.eval_oracle)
        return {
            "episode": episode,
            **{k: row[k] if row[k] is not None else float("nan") for k in EVAL_COLUMNS[1:-1]},
            "wall_s": self.wall_s,
        }

    def select(self, episode: int) -> dict | None:
        """Score the agent on the selection starts; keep its networks in best.pt when it beats
        every earlier score (success within the budget; ties keep the earlier weights)."""
        if self.select_starts is None:
            return None
        eps = rollout(self.agent, self.world, self.select_starts, self.eval_settings()["seed"])
        score = float(eps.success.mean())
        best = score > self.best["score"]
        if best:
            self.best = {"score": score, "episode": episode}
            save_checkpoint(self.run.best_checkpoint, self.best_state())
        return {
            "episode": episode,
            "success_rate": score,
            "violation_rate": float(eps.violation.mean()),
            "timeout_rate": float(eps.timeout.mean()),
            "best": best,
        }

    def best_state(self) -> dict:
        """The networks only (what evaluation and transfer need), with their episode."""
        return {
            "format": CHECKPOINT_FORMAT,
            "episode": self.best["episode"],
            "score": self.best["score"],
            "modules": {n: m.state_dict() for n, m in self.agent.modules().items()},
        }

    def final_eval(self) -> dict:
        ev = self.eval_settings()
        starts = evaluation_starts(self.world, self.cfg["final_eval_episodes"], ev["seed"])
        oracle = oracle_steps(self.world, starts)
        row = self.evaluate(starts, oracle)
        atomic_write_text(self.run.final_eval, json.dumps({"rows": [row]}, indent=2) + "\n")
        if self.run.best_checkpoint.is_file():
            # copies: state_dict() shares the parameters that load_modules overwrites
            final_state = {
                n: {k: v.clone() for k, v in m.state_dict().items()}
                for n, m in self.agent.modules().items()
            }
            load_modules(self.agent, load_checkpoint(self.run.best_checkpoint))
            best = {
                **self.evaluate(starts, oracle),
                "checkpoint": "best",
                "best_episode": self.best["episode"],
                "select_success": self.best["score"],
            }
            atomic_write_text(
                self.run.final_eval_best, json.dumps({"rows": [best]}, indent=2) + "\n"
            )
            for n, m in self.agent.modules().items():
                m.load_state_dict(final_state[n])
        return row

    # -- one episode -----------------------------------------------------------------------
    def choose_action(self, obs: np.ndarray, step: int) -> tuple[int, bool]:
        """(action, taken by a teacher?); the transfer learner overrides this."""
        return self.agent.explore(obs, step), False

    def store_transition(self, by_teacher: bool) -> bool:
        """Whether a transition starting with this step enters the replay (all, by default)."""
        return True

    def begin_episode(self, obs: np.ndarray) -> None:
        self.agent.begin_episode(obs)

    def draw_start(self) -> np.ndarray:
        """This episode's start: uniform (docs/model.md, section 6); with ``long_start_share`` > 0
        that often a long mission."""
        share = self.cfg["long_start_share"]
        if share > 0.0 and self.starts_rng.random() < share:
            return sample_far_starts(
                self.world, 1, self.starts_rng, self.cfg["long_start_min_steps"]
            )
        return sample_starts(self.world, 1, self.starts_rng)

    def run_episode(self, batch: UAVBatch) -> dict:
        start = self.draw_start()
        obs = np.asarray(batch.reset(start), np.float32)[0]  # what the agent sees: the position
        self.begin_episode(obs)
        ret = cost = 0.0
        teacher = 0
        step = 0
        while not batch.done[0]:
            action, by_teacher = self.choose_action(obs, step)
            teacher += int(by_teacher)
            out = batch.step(np.array([action]))
            nxt = np.array(out.observation[0], np.float32)
            self.agent.observe(
                obs,
                action,
                out.cost[0],
                out.constraint_cost[0],
                out.reward[0],
                nxt,
                bool(out.terminated[0]),
                bool(out.truncated[0]),
                store=self.store_transition(by_teacher),
            )
            ret += float(out.reward[0])
            cost += float(out.cost[0])
            obs = nxt
            step += 1
        return {
            "steps": int(batch.steps[0]),
            "return": ret,
            "cost": cost,
            "failures": int(batch.failures[0]),
            "success": bool(batch.success[0]),
            "violation": bool(batch.failures[0] > self.world.failure_budget),
            "teacher_share": teacher / max(step, 1),
            "eps": self.agent.episode_slack(),  # the log's name for eps', the paper's symbol
        }

    # -- the run ---------------------------------------------------------------------------
    def train(
        self,
        on_episode: Callable[[int, dict, dict], None] | None = None,
        stop_after: int | None = None,
    ) -> dict | None:
        """Train to ``cfg['episodes']`` (or stop after ``stop_after`` episodes, for tests).
        Returns the final evaluation row when training completes."""
        done = self.restore()
        total = self.cfg["episodes"]
        episodes = CsvLog(self.run.episodes_csv, EPISODE_COLUMNS)
        evals = CsvLog(self.run.evals_csv, EVAL_COLUMNS)
        selects = (
            CsvLog(self.run.select_csv, SELECT_COLUMNS) if self.select_starts is not None else None
        )
        batch = UAVBatch(self.world, 1)
        recent = deque(maxlen=100)
        try:
            if done == 0:
                evals.write(self.periodic_eval(0))
                if selects is not None:
                    selects.write(self.select(0))
            t_last = time.perf_counter()
            for ep in range(done, total):
                if stop_after is not None and ep - done >= stop_after:
                    return None
                raise_if_interrupted()  # a Ctrl-C that Numba's compiler swallowed
                stats = self.run_episode(batch)
                self.agent.end_episode()
                now = time.perf_counter()
                self.wall_s += now - t_last
                t_last = now
                row = {"episode": ep, **stats, "wall_s": self.wall_s}
                episodes.write(row)
                recent.append(stats)
                finished = ep + 1
                if finished % self.cfg["eval_every"] == 0 or finished == total:
                    evals.write(self.periodic_eval(finished))
                    if selects is not None:
                        selects.write(self.select(finished))
                if finished % self.cfg["checkpoint_every"] == 0 or finished == total:
                    save_checkpoint(self.run.checkpoint, self.state())
                    self.run.drop_backup()  # a --force replacement is now this run
                if on_episode is not None:
                    on_episode(
                        finished,
                        row,
                        {
                            "success": float(np.mean([s["success"] for s in recent])),
                            "failures": float(np.mean([s["failures"] for s in recent])),
                            "teacher": float(np.mean([s["teacher_share"] for s in recent])),
                        },
                    )
                t_last = time.perf_counter()
        finally:
            episodes.close()
            evals.close()
            if selects is not None:
                selects.close()
            self.agent.close()
        return self.final_eval()
