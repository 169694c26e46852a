"""Result tables: rich on screen; JSON, CSV, Markdown and LaTeX (booktabs) on disk."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from pathlib import Path

from uavtl_cli.io import atomic_write_text

CellText = Callable[[dict, str, str], str]  # (row, key, format) -> the cell's text

# (key, header, format) of the columns shown in every table format.
COLUMNS = [
    ("policy", "policy", "{}"),
    ("run", "run", "{}"),
    ("env", "env", "{}"),
    ("band", "band", "{}"),
    ("episodes", "episodes", "{}"),
    ("success_rate", "success", "{:.3f}"),
    ("success_ci95", "95% CI", "[{:.3f}, {:.3f}]"),
    ("oracle_success_rate", "oracle", "{:.3f}"),
    ("normalized_success", "normalised", "{:.3f}"),
    ("mean_steps", "mean steps", "{:.1f}"),
    ("steps_ratio_to_oracle", "steps/oracle", "{:.3f}"),
    ("mean_failures", "failures/ep", "{:.2f}"),
    ("violation_rate", "violations", "{:.3f}"),
    ("timeout_rate", "timeouts", "{:.3f}"),
]


def _cell(row: dict, key: str, fmt: str) -> str:
    value = row.get(key)
    if value is None:
        return "-"
    if isinstance(value, list):
        return fmt.format(*value)
    return fmt.format(value)


def rich_table(rows: list[dict], title: str):
    from rich.table import Table

    table = Table(title=title)
    for key, header, _ in COLUMNS:
        table.add_column(
            header, justify="left" if key in ("policy", "run", "env", "band") else "right"
        )
    for row in rows:
        table.add_row(*(_cell(row, k, f) for k, _, f in COLUMNS))
    return table


def pipe_table(rows: list[dict], columns: list[tuple[str, str, str]], text: CellText) -> str:
    """A Markdown table of ``(key, header, format)`` columns, each cell written by ``text``;
    shared with the report's tables, which write their cells differently."""
    lines = [
        "| " + " | ".join(h for _, h, _ in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    lines += ["| " + " | ".join(text(r, k, f) for k, _, f in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def markdown_table(rows: list[dict]) -> str:
    return pipe_table(rows, COLUMNS, _cell)


def _latex_escape(text: str) -> str:
    for a, b in (
        ("\\", r"\textbackslash{}"),
        ("_", r"\_"),
        ("%", r"\%"),
        ("&", r"\&"),
        ("#", r"\#"),
        (">=", r"$\geq$"),  # text-mode < and > are other glyphs in LaTeX's default encoding
        ("<=", r"$\leq$"),
    ):
        text = text.replace(a, b)
    return text


def tex_table(
    rows: list[dict],
    columns: list[tuple[str, str, str]],
    text: CellText,
    caption: str,
    align: str,
    escape: Callable[[str], str] = _latex_escape,
) -> str:
    """A booktabs LaTeX table of ``(key, header, format)`` columns, each cell written by
    ``text`` and escaped by ``escape``; shared with the report's tables."""
    head = " & ".join(escape(h) for _, h, _ in columns)
    body = "\n".join(
        " & ".join(escape(text(r, k, f)) for k, _, f in columns) + r" \\" for r in rows
    )
    return (
        "\\begin{table}[t]\n\\centering\n\\small\n"
        f"\\caption{{{escape(caption)}}}\n"
        f"\\begin{{tabular}}{{{align}}}\n\\toprule\n"
        f"{head} \\\\\n\\midrule\n{body}\n\\bottomrule\n\\end{{tabular}}\n\\end{{table}}\n"
    )


def latex_table(rows: list[dict], caption: str = "Evaluation") -> str:
    return tex_table(rows, COLUMNS, _cell, caption, "l" * 4 + "r" * (len(COLUMNS) - 4))


def csv_table(rows: list[dict]) -> str:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow(
            {
                k: (json.dumps(v) if isinstance(v, list) else ("" if v is None else v))
                for k, v in r.items()
            }
        )
    return buf.getvalue()


def write_tables(
    rows: list[dict], out_dir: str | Path, stem: str = "eval", caption: str = "Evaluation"
) -> list[Path]:
    """Write ``stem``.json/.csv/.md/.tex into ``out_dir`` (each atomically)."""
    out = Path(out_dir)
    return [
        atomic_write_text(out / f"{stem}.json", json.dumps({"rows": rows}, indent=2) + "\n"),
        atomic_write_text(out / f"{stem}.csv", csv_table(rows)),
        atomic_write_text(out / f"{stem}.md", markdown_table(rows)),
        atomic_write_text(out / f"{stem}.tex", latex_table(rows, caption)),
    ]
