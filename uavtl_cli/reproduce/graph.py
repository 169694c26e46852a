"""The job graph of a reproduction: city -> teachers (sub6) -> transfers (mmWave) -> evaluation
tables -> report, with the scratch baselines and the d_th sweep beside them.

Run names are readable and deterministic, so a second ``uavtl reproduce`` finds the first one's
folders: ``{env}-{algo}-sub6-s{seed}`` (teacher), ``{env}-{algo}-mmwave-scratch-s{seed}``,
``{env}-{algo}-tl-s{seed}`` (transfer), ``{env}-{algo}-tl-no-{option}-s{seed}`` (an ablation:
weights, advice or prefill off) and ``{env}-{algo}-dth{d}-s{seed}`` (sweep).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from uavtl_cli.errors import BadInputError
from uavtl_cli.reproduce.jobs import Job, output_state, plain, stored_config_problem
from uavtl_cli.reproduce.profiles import Profile, get_profile

EVAL_ROOT = "eval/reproduce"
REPORT_DIR = "report"
# relative cost of one training episode (robust updates take about twice a dueling update's
# time, docs/performance.md), to start the longest chains first
_EPISODE_COST = {"robust": 2.0, "dueling": 1.0}
# training keys that every job of the grid sets for itself, over a learner preset's
JOB_KEYS = ("algo", "episodes", "seed", "final_eval_episodes")


def default_scenario(env: str) -> dict:
    from uavtl_cli.config.scenario import load_scenario

    return load_scenario(env, None)


def build_graph(
    profile: str | Profile,
    envs: Iterable[str] | None = None,
    seeds: int | None = None,
    scenarios: dict[str, dict] | Callable[[str], dict] | None = None,
) -> list[Job]:
    """Every job of the sweep in dependency order (a job comes after its dependencies).

    ``scenarios`` maps an env name to its resolved scenario (tests use tiny ones); by default the
    shipped scenario of that name is loaded."""
    from uavtl_cli.config.presets import overlay
    from uavtl_cli.config.scenario import with_overrides
    from uavtl_cli.config.training import resolve_training
    from uavtl_cli.maps.cache import default_map_path
    from uavtl_cli.transfer.api import learner_config

    prof = get_profile(profile)
    envs = list(dict.fromkeys(envs or prof.envs))
    n_seeds = prof.seeds if seeds is None else seeds
    if not envs:
        raise BadInputError("--envs: name at least one city")
    if n_seeds < 1:
        raise BadInputError("--seeds must be >= 1")
    if isinstance(scenarios, dict):
        table = scenarios

        def load(env: str) -> dict:
            if env not in table:
                raise BadInputError(f"unknown env '{env}' (choose from {', '.join(table)})")
            return table[env]

    else:
        load = scenarios or default_scenario

    jobs: dict[str, Job] = {}
    groups: dict[tuple[str, str, int], dict] = {}  # (env, band, d_th) -> eval group

    def add(job: Job) -> str:
        jobs.setdefault(job.id, job)
        return job.id

    learner = {"learner": prof.learner} if prof.learner is not None else {}
    # each job sets these itself (below), for its teacher and its learner alike
    learner_keys = {k: v for k, v in plain(prof.learner_keys).items() if k not in JOB_KEYS}

    def tcfg(algo: str, episodes: int, seed: int) -> dict:
        data = {
            **overlay(plain(prof.training), learner_keys),
            "algo": algo,
            "episodes": episodes,
            "seed": seed,
            "final_eval_episodes": prof.eval_episodes,
        }
        return resolve_training(data, f"profile {prof.name}")

    def train_job(name, env, band, scenario, cfg, city_id) -> Job:
        config = {"env": env, "band": band, **learner, "scenario": scenario, "training": cfg}
        cost = cfg["episodes"] * _EPISODE_COST[cfg["algo"]]
        return Job(f"train:{name}", "train", f"runs/{name}", config, (city_id,), cost)

    def transfer_job(name, env, scenario, teacher: Job, cfg, off: str | None = None) -> Job:
        options = {**plain(prof.transfer), **({off: False} if off else {})}
        # the preset's keys over the teacher's, as `uavtl transfer --learner` applies them
        learner_cfg = learner_config(
            cfg,
            {},
            bool(options.get("weights", True)),
            config_data=learner_keys or None,
            config_source=f"profile {prof.name}: learner keys",
        )
        config = {
            "env": env,
            "band": "mmwave",
            **learner,
            "teacher": teacher.name,
            "scenario": scenario,
            "training": plain(learner_cfg),
            "transfer": options,
        }
        cost = cfg["episodes"] * _EPISODE_COST[cfg["algo"]] * 1.2
        return Job(f"transfer:{name}", "transfer", f"runs/{name}", config, (teacher.id,), cost)

    def grouped(env: str, band: str, d_th: int, scenario: dict, job: Job, city_id: str) -> None:
        group = groups.setdefault((env, band, d_th), {"scenario": scenario, "ids": [city_id]})
        if job.id not in group["ids"]:
            group["ids"].append(job.id)

    for env in envs:
        scenario = plain(load(env))
        if scenario["name"] != env:
            scenario = {**scenario, "name": env}
        city_out = default_map_path(Path("."), scenario).as_posix()
        city_id = add(Job(f"city:{env}", "city", city_out, {"scenario": scenario}, (), 1.0))
        d_default = scenario["mission"]["failure_budget"]
        for seed in range(n_seeds):
            for algo in prof.algos:
                cfg = tcfg(algo, prof.episodes, seed)
                teacher = train_job(
                    f"{env}-{algo}-sub6-s{seed}", env, "sub6", scenario, cfg, city_id
                )
                add(teacher)
                grouped(env, "sub6", d_default, scenario, teacher, city_id)
                scratch = train_job(
                    f"{env}-{algo}-mmwave-scratch-s{seed}", env, "mmwave", scenario, cfg, city_id
                )
                add(scratch)
                grouped(env, "mmwave", d_default, scenario, scratch, city_id)
                transfer = transfer_job(f"{env}-{algo}-tl-s{seed}", env, scenario, teacher, cfg)
                add(transfer)
                grouped(env, "mmwave", d_default, scenario, transfer, city_id)
                if env != prof.sweep_env:
                    continue
                for option in prof.ablations if algo in prof.ablation_algos else ():
                    ablation = transfer_job(
                        f"{env}-{algo}-tl-no-{option}-s{seed}",
                        env,
                        scenario,
                        teacher,
                        cfg,
                        off=option,
                    )
                    add(ablation)
                    grouped(env, "mmwave", d_default, scenario, ablation, city_id)
                for d in prof.sweep_d_th:
                    sweep_scenario = plain(with_overrides(scenario, {"mission.failure_budget": d}))
                    sweep_cfg = tcfg(algo, prof.sweep_episodes, seed)
                    job = train_job(
                        f"{env}-{algo}-dth{d}-s{seed}",
                        env,
                        "sub6",
                        sweep_scenario,
                        sweep_cfg,
                        city_id,
                    )
                    if job.config == teacher.config:  # the teacher is this sweep point
                        job = teacher
                    add(job)
                    grouped(env, "sub6", d, sweep_scenario, job, city_id)

    eval_ids = []
    for (env, band, d_th), group in groups.items():
        name = f"{env}-{band}-dth{d_th}"
        config = {
            "env": env,
            "band": band,
            "d_th": d_th,
            "episodes": prof.eval_episodes,
            "seed": group["scenario"]["evaluation"]["seed"],
            "scenario": group["scenario"],
            "runs": [jobs[i].name for i in group["ids"][1:]],
        }
        eval_ids.append(
            add(Job(f"eval:{name}", "eval", f"{EVAL_ROOT}/{name}", config, tuple(group["ids"])))
        )
    runs = [j for j in jobs.values() if j.kind in ("train", "transfer")]
    add(
        Job(
            "report:report",
            "report",
            REPORT_DIR,
            {
                "profile": prof.name,
                "runs": [j.name for j in runs],
                "evals": [jobs[e].output for e in eval_ids],
            },
            tuple(eval_ids),
        )
    )
    return list(jobs.values())


# -- planning -------------------------------------------------------------------------------


@dataclass
class Plan:
    """Per job: done (finished earlier), or what running it will do (new, resume, restart)."""

    jobs: list[Job]
    state: dict[str, str]

    @property
    def pending(self) -> list[Job]:
        return [j for j in self.jobs if self.state[j.id] != "done"]


def check_graph(jobs: list[Job]) -> None:
    """Dependencies exist and come first (the graph is acyclic)."""
    seen: set[str] = set()
    for job in jobs:
        missing = [d for d in job.deps if d not in seen]
        if missing:
            raise ValueError(f"{job.id}: dependency {missing[0]} is unknown or comes later")
        seen.add(job.id)


def plan(jobs: list[Job], workdir: Path) -> Plan:
    """The state of every job from what the work directory holds.

    Runs are judged by their own folders (a finished run stays finished even if its teacher's
    folder was deleted). Evaluation tables and the report are derived: they count as done only
    when their stored config matches and nothing they depend on runs this time. A run folder
    made with other settings is an error: one line, before anything runs."""
    check_graph(jobs)
    problems = [
        p
        for j in jobs
        if j.kind in ("train", "transfer")
        if (p := stored_config_problem(j, workdir))
    ]
    if problems:
        more = f" (and {len(problems) - 1} more run folders)" if len(problems) > 1 else ""
        raise BadInputError(problems[0] + more)
    state: dict[str, str] = {}
    for job in jobs:
        own = output_state(job, workdir)
        derived = job.kind in ("eval", "report")
        if derived and own == "done" and any(state[d] != "done" for d in job.deps):
            own = "restart"
        state[job.id] = own
    return Plan(jobs, state)


def dependents(jobs: list[Job]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {j.id: [] for j in jobs}
    for job in jobs:
        for dep in job.deps:
            out[dep].append(job.id)
    return out


def priorities(jobs: list[Job]) -> dict[str, float]:
    """Longest remaining chain of costs from each job to the end (critical path first)."""
    after = dependents(jobs)
    prio: dict[str, float] = {}
    for job in reversed(jobs):
        prio[job.id] = job.cost + max((prio[d] for d in after[job.id]), default=0.0)
    return prio
