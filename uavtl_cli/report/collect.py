"""Find run folders, read what a report needs from them, classify and group them over seeds.

A report is built from the files a run leaves behind (config.yaml, metrics/*.csv,
final_eval.json, checkpoints/latest.pt), never by training: this module turns paths into
``RunInfo`` records that the figure and table builders share.
"""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavtl_cli.errors import BadInputError
from uavtl_cli.training.runs import RunDir

# Transfer options that an ablation switches off (docs/model.md, section 10, plus the transfer
# module's teacher_transitions), in the order of their labels.
TRANSFER_OPTIONS = ("weights", "advice", "prefill", "teacher_transitions")
FULL = "full"  # the ablation label of a transfer run with every option on
NO_ABLATION = "-"  # teachers and scratch runs
# Training keys that change a run's speed or name its seed, not what the seeds of one
# configuration share (the policy process is bit-identical to the in-process update).
SEED_AND_SPEED_KEYS = frozenset({"seed", "torch_threads", "policy_process", "checkpoint_every"})
# Transfer keys that name each seed's own teacher run.
TEACHER_IDENTITY_KEYS = frozenset({"teacher", "teacher_config_sha256", "teacher_city_sha256"})


@dataclass
class RunInfo:
    """One run folder, classified. ``final`` is None for an unfinished run."""

    run: RunDir
    env: str
    band: str
    kind: str  # "teacher" (sub6), "scratch" (mmwave) or "transfer"
    algo: str
    seed: int
    d_th: int
    teacher: str | None = None
    teacher_algo: str | None = None
    ablation: str = NO_ABLATION
    transfer: dict | None = None
    scenario: dict = field(default_factory=dict)
    final: dict | None = None
    episodes: dict[str, np.ndarray] = field(default_factory=dict)
    evals: dict[str, np.ndarray] = field(default_factory=dict)
    settings: dict[str, str] = field(default_factory=dict)  # ``config_settings`` of the run

    @property
    def name(self) -> str:
        return self.run.name

    @property
    def finished(self) -> bool:
        return self.final is not None

    @property
    def has_checkpoint(self) -> bool:
        return self.run.checkpoint.is_file()

    @property
    def workdir(self) -> Path | None:
        """The work directory the run lives in (``WORKDIR/runs/NAME``), if it does. Resolved,
        so a run given by a relative path (``uavtl report NAME`` inside ``runs/``) counts."""
        parent = self.run.root.resolve().parent
        return parent.parent if parent.name == "runs" else None

    def group_key(self) -> tuple:
        return (
            self.env,
            self.band,
            self.kind,
            self.algo,
            self.teacher_algo or "-",
            self.d_th,
            self.ablation,
        )


class Skip(Exception):  # noqa: N818 - a control-flow signal, not an error
    """A figure or table that the runs at hand cannot give; the message says why."""


GROUP_FIELDS = ("env", "band", "kind", "algo", "teacher_algo", "d_th", "ablation")


def _is_run(path: Path) -> bool:
    return (path / "config.yaml").is_file()


def _runs_in(folder: Path) -> list[Path]:
    return sorted((p for p in folder.iterdir() if p.is_dir() and _is_run(p)), key=lambda p: p.name)


def resolve_paths(paths: Iterable[Path]) -> tuple[list[Path], list[Path]]:
    """(run folders, work directories given): each path is a run folder, a ``runs/`` folder or
    a work directory holding ``runs/``. Anything else is bad input (one line)."""
    runs: list[Path] = []
    workdirs: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if not path.exists():
            raise BadInputError(f"{path}: no such run folder or work directory")
        if not path.is_dir():
            raise BadInputError(f"{path}: not a folder (give a run folder, runs/ or a work dir)")
        if _is_run(path):
            runs.append(path)
        elif (path / "runs").is_dir():
            found = _runs_in(path / "runs")
            if not found:
                raise BadInputError(f"{path}: no runs in {path / 'runs'}")
            runs += found
            workdirs.append(path)
        else:
            found = _runs_in(path)
            if not found:
                raise BadInputError(
                    f"{path}: neither a run folder (config.yaml) nor a folder with runs"
                )
            runs += found
            if path.resolve().name == "runs":  # resolved: ``.`` inside runs/ counts
                workdirs.append(path.resolve().parent)
    unique: dict[Path, Path] = {}
    for r in runs:
        unique.setdefault(r.resolve(), r)
    if not unique:
        raise BadInputError("no runs given")
    return list(unique.values()), workdirs


def read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    """A metrics CSV as float columns (empty dict when missing); unparsable cells become NaN,
    a file that is not CSV text is bad input (the run is skipped)."""
    if not path.is_file():
        return {}
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise BadInputError(f"{path}: unreadable metrics log ({type(exc).__name__})") from None
    if not rows:
        return {}
    out: dict[str, np.ndarray] = {}
    for key in rows[0]:
        values = []
        for r in rows:
            try:
                values.append(float(r.get(key) or "nan"))
            except ValueError:
                values.append(float("nan"))
        out[key] = np.asarray(values, dtype=float)
    return out


def _ablation_label(transfer: dict) -> str:
    """The run's variant: "full", or what it switched off. Advice limited to the first N
    episodes is a variant of its own ("advice N"), never summed with the full transfer."""
    off = [f"no {opt}" for opt in TRANSFER_OPTIONS if transfer.get(opt, True) is False]
    until = transfer.get("advice_episodes")
    if until is not None and transfer.get("advice", True) is not False:
        off.append(f"advice {until}")
    return FULL if not off else ", ".join(off)


def flatten(d: dict, prefix: str = "") -> dict:
    """A nested mapping as one level of ``prefix.key.subkey: value``."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def config_settings(config: dict) -> dict[str, str]:
    """What the seeds of one configuration share: the training keys (the other algorithm's
    section left out) and the transfer keys, flattened to ``section.key: repr(value)``,
    without the seed, the speed-only keys and the teacher's name."""
    training = config.get("training") or {}
    unused = {"robust": "dueling", "dueling": "robust"}.get(training.get("algo"))
    skip = SEED_AND_SPEED_KEYS | {unused}
    kept = {k: v for k, v in training.items() if k not in skip}
    transfer = config.get("transfer") or training.get("transfer")
    if isinstance(transfer, dict):
        kept["transfer"] = {k: v for k, v in transfer.items() if k not in TEACHER_IDENTITY_KEYS}
    return {k: repr(v) for k, v in flatten(kept).items()}


def read_run(path: Path) -> RunInfo:
    """Classify one run folder and read its metrics. Raises BadInputError when unreadable."""
    run = RunDir(Path(path))
    config = run.read_config()  # checked: its sections are there, its band sub6 or mmwave
    scenario = config["scenario"]
    training = config["training"]
    band = config["band"]
    transfer = config.get("transfer") or training.get("transfer") or None
    kind = "transfer" if transfer else ("teacher" if band == "sub6" else "scratch")
    final = run.read_final_eval()  # a damaged one: the run is skipped with a note
    return RunInfo(
        run=run,
        env=str(config.get("env") or scenario.get("name", "?")),
        band=band,
        kind=kind,
        algo=str(training.get("algo", "?")),
        seed=int(training.get("seed", 0)),
        d_th=int(scenario.get("mission", {}).get("failure_budget", 10)),
        teacher=(transfer or {}).get("teacher"),
        teacher_algo=(transfer or {}).get("teacher_algo"),
        ablation=_ablation_label(transfer) if transfer else NO_ABLATION,
        transfer=transfer,
        scenario=scenario,
        final=final,
        episodes=read_csv_columns(run.episodes_csv),
        evals=read_csv_columns(run.evals_csv),
        settings=config_settings(config),
    )


def collect_runs(paths: Iterable[Path]) -> tuple[list[RunInfo], list[Path], list[str]]:
    """(runs, work directories given, notes). Unreadable run folders are skipped with a note;
    no readable run at all is bad input."""
    folders, workdirs = resolve_paths(paths)
    infos: list[RunInfo] = []
    notes: list[str] = []
    for folder in folders:
        try:
            infos.append(read_run(folder))
        except BadInputError as exc:
            notes.append(f"skipped run folder {folder}: {exc}")
    if not infos:
        raise BadInputError(f"no readable runs in {', '.join(str(f) for f in folders)}")
    notes.extend(pooling_notes(infos))
    unfinished = [i.name for i in infos if not i.finished]
    if unfinished:
        notes.append(
            "unfinished runs (no final_eval.json), left out of the final tables but used in "
            f"the curves: {', '.join(unfinished)}"
        )
    return infos, workdirs, notes


def sort_key(key: tuple) -> tuple:
    """Order group keys with numbers as numbers (d_th 5 before 20) and None as text."""
    return tuple((0, v, "") if isinstance(v, int | float) else (1, 0, str(v)) for v in key)


def group_runs(runs: Iterable[RunInfo]) -> dict[tuple, list[RunInfo]]:
    """Runs grouped by (env, band, kind, algo, teacher_algo, d_th, ablation), i.e. over seeds."""
    groups: dict[tuple, list[RunInfo]] = defaultdict(list)
    for r in runs:
        groups[r.group_key()].append(r)
    return dict(sorted(groups.items(), key=lambda kv: sort_key(kv[0])))


def pooling_notes(runs: Iterable[RunInfo]) -> list[str]:
    """Warnings for groups that are not seeds of one configuration: the report averages a
    group's runs as seeds, so runs that differ in a training or transfer key (a benchmark's
    configuration beside the default, a 150-episode run beside a 5000-episode one), or that
    repeat a seed, would be averaged without it showing in the tables."""
    notes = []
    for key, group in group_runs(runs).items():
        label = "/".join(str(v) for v in key)
        keys = sorted({k for r in group for k in r.settings})
        differ = [k for k in keys if len({r.settings.get(k) for r in group}) > 1]
        if differ:
            shown = ", ".join(differ[:6]) + (
                f" and {len(differ) - 6} more" if len(differ) > 6 else ""
            )
            notes.append(
                f"group {label} pools runs whose configurations differ in {shown} "
                f"({', '.join(sorted(r.name for r in group))}): its rows average them as seeds "
                "of one configuration; report such runs from separate folders"
            )
        repeats = [seed for seed, n in sorted(Counter(r.seed for r in group).items()) if n > 1]
        for seed in repeats:
            names = sorted(r.name for r in group if r.seed == seed)
            notes.append(
                f"group {label}: seed {seed} is counted {len(names)} times "
                f"({', '.join(names)}): repeats of one seed are not independent seeds"
            )
    return notes


def default_d_th(env: str, runs: Iterable[RunInfo]) -> int:
    """The d_th an environment's curves use: the shipped scenario's failure budget (the
    schema's default for a custom city) when some run has it, else the most common one."""
    from uavtl_cli.config.scenario import load_scenario, shipped_envs
    from uavtl_cli.config.schema import defaults

    if env in shipped_envs():
        preferred = int(load_scenario(env)["mission"]["failure_budget"])
    else:
        preferred = int(defaults()["mission"]["failure_budget"])
    values = [r.d_th for r in runs if r.env == env]
    if not values or preferred in values:
        return preferred
    counts = {v: values.count(v) for v in set(values)}
    return min(counts, key=lambda v: (-counts[v], v))


def mean_sd(values: Iterable[float | None]) -> tuple[float | None, float | None, int]:
    """(mean, sample SD, n) over the finite values; SD is 0 for one value, None for none."""
    arr = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if arr.size == 0:
        return None, None, 0
    sd = float(arr.std(ddof=1)) if arr.size > 1 else 0.0
    return float(arr.mean()), sd, int(arr.size)
