"""Report tables as text: the cells (``mean ± SD`` over seeds, bounds marked) and the four
files of each table (JSON, CSV, Markdown, LaTeX booktabs), written atomically.

Why apart from the rows (report/tables.py): what a table holds and how it is shown change for
different reasons; claims.py shows its cells the same way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from uavtl_cli.evaluation.tables import Column, csv_table, latex_escape, pipe_table, tex_table
from uavtl_cli.io import atomic_write_text

# A column (evaluation/tables.Column) whose key ends in "*" is shown as mean ± SD of the row's
# KEY_mean and KEY_sd.


def _fmt(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float) and fmt == "{}":
        fmt = "{:.3f}"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def cell(row: dict, key: str, fmt: str) -> str:
    """A cell as text: ``mean ± SD`` for a ``KEY*`` column (the mean alone for one seed), marked
    where the value is only a bound (``with_bound``)."""
    if not key.endswith("*"):
        text = _fmt(row.get(key), fmt)
        return text if text == "-" else with_bound(row, key, text)
    base = key[:-1]
    mean, sd = row.get(f"{base}_mean"), row.get(f"{base}_sd")
    if mean is None:
        return "-"
    n = row.get(f"{base}_n", row.get("n_seeds", 1))
    text = _fmt(mean, fmt)
    if sd is not None and n is not None and n >= 2:
        text += f" ± {_fmt(sd, fmt.replace('+', ''))}"
    text = with_bound(row, base, text)
    total = row.get("n_seeds")
    if total is not None and n is not None and n < total:
        text += f" ({n} of {total})"  # the seeds where the value exists (e.g. a time reached)
    return text


def with_bound(row: dict, key: str, text: str) -> str:
    """``text`` (the value of ``key`` in ``row``) marked as a bound where it is one: a pair's
    ``KEY_bound`` (">=" or "<=", e.g. a time ratio whose TL run was at the level before any
    training) goes in front; over seeds, ``KEY_bounds`` (how many of the seeds' values are
    bounds) puts the common kind in front when every value is one, else says how many are."""
    bound = row.get(f"{key}_bound")
    count = row.get(f"{key}_bounds")
    n = row.get(f"{key}_n", row.get("n_seeds"))
    if count is None:  # a single pair
        return f"{bound} {text}" if bound else text
    if count and bound and count == n:
        return f"{bound} {text}"
    return f"{text} ({count} of {n} bounds)" if count else text


def _texts(rows: list[dict], columns: list[Column]) -> list[list[str]]:
    return [[cell(r, k, f) for k, _, f in columns] for r in rows]


def markdown(rows: list[dict], columns: list[Column]) -> str:
    return pipe_table([h for _, h, _ in columns], _texts(rows, columns))


def _tex(text: str) -> str:
    return latex_escape(text).replace("±", r"$\pm$").replace("->", r"$\to$")


def latex(rows: list[dict], columns: list[Column], caption: str) -> str:
    align = "".join("l" if f == "{}" and not k.endswith("*") else "r" for k, _, f in columns)
    return tex_table([h for _, h, _ in columns], _texts(rows, columns), caption, align, _tex)


def write_table(
    rows: list[dict], columns: list[Column], out_dir: Path, stem: str, caption: str
) -> list[Path]:
    """``stem``.json/.csv/.md/.tex in ``out_dir``, each written atomically."""
    return [
        atomic_write_text(out_dir / f"{stem}.json", json.dumps({"rows": rows}, indent=2) + "\n"),
        atomic_write_text(out_dir / f"{stem}.csv", csv_table(rows)),
        atomic_write_text(out_dir / f"{stem}.md", markdown(rows, columns)),
        atomic_write_text(out_dir / f"{stem}.tex", latex(rows, columns, caption)),
    ]
