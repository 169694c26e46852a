"""Result tables: rich on screen; JSON, CSV, Markdown and LaTeX (booktabs) on disk."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from pathlib import Path

from uavtl_cli.io import atomic_write_text

# (key, header, format) of a table column.
Column = tuple[str, str, str]

# The columns shown in every format of the evaluation table.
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


def pipe_table(headers: list[str], lines: list) -> str:
    """A Markdown table of text cells; every table family (evaluation, compare, report)
    formats its cells its own way and shows them through this and ``tex_table``."""
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(cells) + " |" for cells in lines]
    return "\n".join(out) + "\n"


def _texts(rows: list[dict]) -> list[list[str]]:
    return [[_cell(r, k, f) for k, _, f in COLUMNS] for r in rows]


def markdown_table(rows: list[dict]) -> str:
    return pipe_table([h for _, h, _ in COLUMNS], _texts(rows))


def latex_escape(text: str) -> str:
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
    headers: list[str],
    lines: list,
    caption: str,
    align: str,
    escape: Callable[[str], str] = latex_escape,
) -> str:
    """A booktabs LaTeX table of text cells, each escaped by ``escape``."""

    def row(cells) -> str:
        return " & ".join(escape(c) for c in cells)

    body = "\n".join(row(cells) + r" \\" for cells in lines)
    return (
        "\\begin{table}[t]\n\\centering\n\\small\n"
        f"\\caption{{{escape(caption)}}}\n"
        f"\\begin{{tabular}}{{{align}}}\n\\toprule\n"
        f"{row(headers)} \\\\\n\\midrule\n{body}\n\\bottomrule\n\\end{{tabular}}\n\\end{{table}}\n"
    )


def latex_table(rows: list[dict], caption: str = "Evaluation") -> str:
    headers = [h for _, h, _ in COLUMNS]
    return tex_table(headers, _texts(rows), caption, "l" * 4 + "r" * (len(COLUMNS) - 4))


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
