"""Run folders (docs/model.md, section 12): names, layout, resolved config and metadata."""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import yaml

from uavtl_cli import __version__
from uavtl_cli.config.migrate import FORMAT_VERSION, migrate
from uavtl_cli.config.stored import stored_value_problem
from uavtl_cli.errors import BadInputError
from uavtl_cli.io import atomic_write_text, exclusive_lock, is_safe_name


def validate_run_name(name: str) -> str:
    """Letters, digits, '.', '_' and '-' only (a run name is a folder name: ``is_safe_name``)."""
    if len(name) > 100:
        raise BadInputError(f"invalid run name '{name[:40]}...': at most 100 characters")
    if not is_safe_name(name):
        raise BadInputError(
            f"invalid run name '{name}': use letters, digits, '.', '_' and '-' only, "
            "not starting with '.' or '-'"
        )
    return name


def runs_root(workdir: Path) -> Path:
    return Path(workdir) / "runs"


def existing_runs(workdir: Path) -> list[str]:
    root = runs_root(workdir)
    if not root.is_dir():
        return []
    return sorted(
        (p.name for p in root.iterdir() if is_safe_name(p.name) and (p / "config.yaml").is_file()),
        key=_natural,
    )


def _natural(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def next_run_name(workdir: Path) -> str:
    """run1, run2, ...: the first free number after the highest used."""
    used = [int(m.group(1)) for n in existing_runs(workdir) if (m := re.fullmatch(r"run(\d+)", n))]
    n = max(used, default=0) + 1
    while (runs_root(workdir) / f"run{n}").exists():
        n += 1
    return f"run{n}"


@dataclass(frozen=True)
class RunDir:
    """Paths of one run folder. ``replace``: the folder exists and ``--force`` replaces it;
    it is touched only when the new run's files are written (``replacing``; ``clear_replaced``
    for the sweep), after every input has been checked, so a refused command leaves the old
    run as it was."""

    root: Path
    replace: bool = False
    backup: Path | None = None  # the run this one replaces (``replacing``), until its checkpoint

    @property
    def name(self) -> str:
        return self.root.name

    def drop_backup(self) -> None:
        """Remove the run that this one replaces once this one has a checkpoint: from then on
        an interruption resumes the new run, and the old one is not needed."""
        if self.backup is not None and self.checkpoint.is_file():
            shutil.rmtree(self.backup, ignore_errors=True)

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def meta(self) -> Path:
        return self.root / "meta.json"

    @property
    def episodes_csv(self) -> Path:
        return self.root / "metrics" / "episodes.csv"

    @property
    def evals_csv(self) -> Path:
        return self.root / "metrics" / "evals.csv"

    @property
    def checkpoint(self) -> Path:
        return self.root / "checkpoints" / "latest.pt"

    @property
    def final_eval(self) -> Path:
        return self.root / "final_eval.json"

    @property
    def select_csv(self) -> Path:
        return self.root / "metrics" / "select.csv"

    @property
    def best_checkpoint(self) -> Path:
        return self.root / "checkpoints" / "best.pt"

    @property
    def final_eval_best(self) -> Path:
        return self.root / "final_eval_best.json"

    def read_final_eval(self) -> dict | None:
        """The final evaluation's row, or None while the run has none; a damaged file is bad
        input (one message for every reader: compare, report, reproduce)."""
        if not self.final_eval.is_file():
            return None
        try:
            row = json.loads(self.final_eval.read_text(encoding="utf-8"))["rows"][0]
            float(row["success_rate"])
        except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
            raise BadInputError(
                f"{self.final_eval}: not a final evaluation ({type(exc).__name__}: {exc})"
            ) from None
        return row

    def read_config(self) -> dict:
        """The stored config, checked (its sections and values) and brought to the current
        format (``config.migrate``: older runs get the values they were trained with)."""
        try:
            data = yaml.safe_load(self.config.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise BadInputError(f"{self.config}: unreadable run config (not UTF-8 text)") from None
        except OSError as exc:
            raise BadInputError(f"{self.config}: unreadable run config ({exc.strerror})") from None
        except yaml.YAMLError:
            raise BadInputError(f"{self.config}: unreadable run config (malformed YAML)") from None
        problem = _config_problem(data)
        if problem:
            raise BadInputError(f"{self.config}: damaged run config ({problem})")
        try:
            return migrate(data)
        except BadInputError as exc:
            raise BadInputError(f"{self.config}: {exc}") from None


def _config_problem(data) -> str | None:
    """What is wrong with a stored run config (None when its sections are there and its values
    pass the current checks). The values are checked, not re-resolved: older runs hold older
    defaults."""
    if not isinstance(data, dict):
        return "not a mapping"
    for key in ("scenario", "training"):
        if not isinstance(data.get(key), dict):
            return f"no '{key}' section"
    if data.get("band") not in ("sub6", "mmwave"):
        return "no band sub6 or mmwave"
    if data["training"].get("algo") not in ("robust", "dueling"):
        return "training.algo is not robust or dueling"
    if "transfer" in data and not isinstance(data["transfer"], dict):
        return "'transfer' is not a mapping"
    return stored_value_problem(data)


def run_lock(root: Path):
    """One process per run folder at a time (a second ``--resume`` of a run still training
    would interleave its logs and checkpoints): a lock beside the folder, ``.NAME.lock``, so
    that ``replacing`` can move the folder while it is held."""
    return exclusive_lock(
        root.with_name(f".{root.name}.lock"),
        f"run '{root.name}' is in use by another uavtl process",
    )


def replaced_backup(root: Path) -> Path:
    """Where ``replacing`` keeps the run it replaces (no run name starts with '.')."""
    return root.with_name(f".{root.name}.replaced")


def interrupted_replacement(root: Path) -> BadInputError:
    """The error for a replacement that a SIGKILL cut short: the backup holds the old run."""
    return BadInputError(
        f"a --force replacement of run '{root.name}' was cut short: "
        f"{replaced_backup(root)} holds the old run; move it back to {root} or delete it"
    )


@contextmanager
def replacing(run: RunDir):
    """The folder of a run that ``--force`` replaces, for writing the new run into: the old
    folder is moved aside to ``.NAME.replaced`` (no run name starts with '.') and removed once
    the new run has a checkpoint (``RunDir.drop_backup``, called by the training loop after
    each checkpoint, so a long run does not keep two runs on disk); a new run that fails or is
    stopped before its first checkpoint is removed and the old folder put back, so nothing
    that existed is lost."""
    if not (run.replace and run.root.exists()):
        yield RunDir(run.root)
        return
    backup = replaced_backup(run.root)
    if backup.exists():
        raise interrupted_replacement(run.root)
    os.replace(run.root, backup)
    new = RunDir(run.root, backup=backup)
    try:
        yield new
    except BaseException:
        if not new.checkpoint.is_file():
            shutil.rmtree(new.root, ignore_errors=True)
            os.replace(backup, new.root)
        raise
    finally:
        if backup.exists() and new.checkpoint.is_file():
            shutil.rmtree(backup, ignore_errors=True)


def clear_replaced(run: RunDir) -> RunDir:
    """Remove the folder that ``--force`` replaces (see ``RunDir.replace``)."""
    if run.replace and run.root.exists():
        shutil.rmtree(run.root)
    return RunDir(run.root)


def versions() -> dict:
    import numba
    import numpy
    import torch

    return {
        "uavtl": __version__,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "platform": platform.platform(),
        # The same seed repeats a run bit for bit on the same kind of CPU; torch picks its
        # kernels by instruction set, so another CPU may round differently (docs/training.md).
        "cpu": cpu_model(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        # the code itself, when it runs from a git checkout: one package version spans many
        # commits whose numerics differ (docs/training.md)
        "git_commit": git_commit(),
    }


def git_commit() -> str | None:
    """The commit of the checkout the package runs from ("+dirty" with uncommitted changes),
    or None (an installed wheel, no git)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def write_run_files(run: RunDir, config: dict, city_hash: str) -> None:
    """config.yaml (fully resolved) and meta.json (versions, command, seed, city hash)."""
    (run.root / "metrics").mkdir(parents=True, exist_ok=True)
    (run.root / "checkpoints").mkdir(parents=True, exist_ok=True)
    stored = {"format_version": FORMAT_VERSION, **config}
    atomic_write_text(run.config, yaml.safe_dump(stored, sort_keys=False, default_flow_style=None))
    meta = {
        "run": run.name,
        "command": " ".join(["uavtl", *sys.argv[1:]]),
        "seed": config["training"]["seed"],
        "city_config_sha256": city_hash,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
    }
    atomic_write_text(run.meta, json.dumps(meta, indent=2) + "\n")
