"""A run's CSV logs (docs/model.md, section 12): their columns, appending a row, and reading them
back on resume, where a damaged log or one that misses checkpointed episodes is a one-line error
that leaves the file as it is."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from uavtl_cli.errors import BadInputError
from uavtl_cli.io import atomic_write_text

EPISODE_COLUMNS = [
    "episode",
    "steps",
    "return",
    "cost",
    "failures",
    "success",
    "violation",
    "teacher_share",
    "eps",
    "wall_s",
]
EVAL_COLUMNS = [
    "episode",
    "success_rate",
    "normalized_success",
    "oracle_success_rate",
    "mean_steps",
    "mean_failures",
    "violation_rate",
    "timeout_rate",
    "wall_s",
]
SELECT_COLUMNS = ["episode", "success_rate", "violation_rate", "timeout_rate", "best"]


def truncate_csv(path: Path, columns: list[str], keep_through: int) -> None:
    """Rewrite ``path`` keeping rows with episode <= ``keep_through`` (header always)."""
    rows = _csv_rows(path, columns)
    rows = [r for r in rows if int(r["episode"]) <= keep_through]
    lines = [",".join(columns)] + [",".join(r[c] for c in columns) for r in rows]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _csv_rows(path: Path, columns: list[str] | None = None) -> list[dict]:
    """The rows of one of a run's logs (none when it is missing); a damaged log, or one
    without ``columns`` in its header, is a one-line error that leaves the file as it is."""
    if not path.is_file():
        return []
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames or []
        missing = [c for c in columns or [] if c not in header]
        if missing and (rows or header):
            raise ValueError(f"no column {missing[0]}")
        for r in rows:
            int(r["episode"])
            if None in r or None in r.values():
                raise ValueError("a row of another width")
    except (OSError, ValueError, KeyError, TypeError, csv.Error) as exc:
        why = str(exc) if str(exc).startswith("no column") else type(exc).__name__
        raise BadInputError(f"{path}: damaged run log ({why})") from None
    return rows


def check_logs_reach(run, done: int) -> None:
    """A resumed run's logs must hold every episode its checkpoint has done (rows are flushed
    before the checkpoint is written), else resuming would leave a hole in them."""
    logged = [
        int(r["episode"])
        for r in _csv_rows(run.episodes_csv, EPISODE_COLUMNS)
        if int(r["episode"]) < done
    ]
    if logged != list(range(done)):
        raise BadInputError(
            f"{run.episodes_csv}: holds {len(logged)} of the {done} episodes that "
            f"{run.checkpoint.name} has done; cannot resume (use --force to train it again)"
        )
    if not any(int(r["episode"]) == 0 for r in _csv_rows(run.evals_csv, EVAL_COLUMNS)):
        raise BadInputError(f"{run.evals_csv}: no evaluation at episode 0; cannot resume")


def logged_episodes(path: Path) -> int:
    """How many training episodes ``metrics/episodes.csv`` holds (its last episode + 1)."""
    return max((int(r["episode"]) + 1 for r in _csv_rows(path)), default=0)


class CsvLog:
    """Append-only CSV with a flush per row (the checkpoint is written after the rows)."""

    def __init__(self, path: Path, columns: list[str]):
        self.columns = columns
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = path.open("a", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=columns, lineterminator="\n")

    def write(self, row: dict) -> None:
        self.writer.writerow({c: _fmt(row[c]) for c in self.columns})
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def _fmt(v) -> str:
    if isinstance(v, bool | np.bool_):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return str(v)
