"""The transfer metrics of one comparison as tables: one metric per line, TL | scratch |
TL vs scratch, for the terminal (rich), Markdown, LaTeX, CSV and JSON."""

from __future__ import annotations

import json
from pathlib import Path

from uavtl_cli.evaluation.budget_test import p_value_text
from uavtl_cli.evaluation.tables import csv_table, pipe_table, tex_table
from uavtl_cli.io import atomic_write_text
from uavtl_cli.transfer.metrics import ratio_bound


# -- tables: one metric per line, TL | scratch | TL vs scratch ----------------------------
def _f(value, fmt: str = "{:.3f}") -> str:
    return "-" if value is None else fmt.format(value)


def _interval(row: dict, who: str) -> str:
    low, high = row.get(f"{who}_start_normalized_low"), row.get(f"{who}_start_normalized_high")
    return "-" if low is None or high is None else f"[{low:.3f}, {high:.3f}]"


def _time_text(value: int | None) -> str:
    return "never" if value is None else str(value)


def _time_ratio_text(row: dict) -> str:
    ratio = row["time_to_threshold_ratio"]
    if ratio is None:
        return "-"
    bound = ratio_bound(row["tl_time_to_threshold"], row["scratch_time_to_threshold"])
    return f"ratio {bound + ' ' if bound else ''}{ratio:.2f}"


def compare_lines(row: dict) -> list[tuple[str, str, str, str]]:
    """(metric, TL, scratch, TL vs scratch) cells of a comparison row, for every table."""
    return [
        (
            "success at episode 0 (jumpstart)",
            _f(row["tl_start_success"]),
            _f(row["scratch_start_success"]),
            _f(row["jumpstart"], "{:+.3f}"),
        ),
        (
            "normalised success at episode 0",
            _f(row["tl_start_normalized"]),
            _f(row["scratch_start_normalized"]),
            _f(row["jumpstart_normalized"], "{:+.3f}"),
        ),
        (
            "normalised success at episode 0, 95 % Wilson interval",
            _interval(row, "tl"),
            _interval(row, "scratch"),
            "-",
        ),
        (
            "final success (asymptotic)",
            f"{row['tl_final_success']:.3f} ({row['tl_final_source']})",
            f"{row['scratch_final_success']:.3f} ({row['scratch_final_source']})",
            _f(row["asymptotic_gain"], "{:+.3f}"),
        ),
        (
            f"episodes to success >= {row['threshold_success']:.3f} "
            f"({row['threshold']:g} x scratch final)",
            _time_text(row["tl_time_to_threshold"]),
            _time_text(row["scratch_time_to_threshold"]),
            _time_ratio_text(row),
        ),
        (
            "area under success curve (mean success)",
            _f(row["tl_area"]),
            _f(row["scratch_area"]),
            "transfer ratio " + _f(row["transfer_ratio"], "{:.2f}"),
        ),
        (
            "training episodes over the failure budget",
            _f(row["tl_violation_share"]),
            _f(row["scratch_violation_share"]),
            "-"
            if row["tl_violation_share"] is None or row["scratch_violation_share"] is None
            else f"{row['tl_violation_share'] - row['scratch_violation_share']:+.3f}",
        ),
        (
            "training episodes over the budget (count; Fisher's exact test)",
            f"{row['tl_violation_episodes']} of {row['tl_episodes']}",
            f"{row['scratch_violation_episodes']} of {row['scratch_episodes']}",
            p_value_text(row["violation_p_lower"], row["violation_p_two_sided"], "TL"),
        ),
        ("teacher share of actions (mean per episode)", _f(row["tl_teacher_share"]), "-", "-"),
        ("trained episodes", str(row["tl_episodes"]), str(row["scratch_episodes"]), "-"),
    ]


def _headers(row: dict) -> list[str]:
    return ["metric", f"TL: {row['tl_run']}", f"scratch: {row['scratch_run']}", "TL vs scratch"]


def compare_title(row: dict) -> str:
    return (
        f"Transfer metrics: {row['tl_run']} vs {row['scratch_run']} ({row['env']} / {row['band']})"
    )


def rich_compare_table(row: dict):
    from rich.table import Table

    table = Table(title=compare_title(row))
    for i, header in enumerate(_headers(row)):
        table.add_column(header, justify="left" if i == 0 else "right")
    for line in compare_lines(row):
        table.add_row(*line)
    return table


def markdown_compare_table(row: dict) -> str:
    return pipe_table(_headers(row), compare_lines(row))


def latex_compare_table(row: dict) -> str:
    return tex_table(_headers(row), compare_lines(row), compare_title(row), "lrrr")


def write_compare_tables(row: dict, out_dir: str | Path, stem: str = "compare") -> list[Path]:
    """``stem``.json ({"rows": [row]}), .csv (the row), .md and .tex (one metric per line)."""
    out = Path(out_dir)
    return [
        atomic_write_text(out / f"{stem}.json", json.dumps({"rows": [row]}, indent=2) + "\n"),
        atomic_write_text(out / f"{stem}.csv", csv_table([row])),
        atomic_write_text(out / f"{stem}.md", markdown_compare_table(row)),
        atomic_write_text(out / f"{stem}.tex", latex_compare_table(row)),
    ]
