"""``write_report``: every figure and table of the paper's section V from existing run folders.

Nothing is trained: the report reads config.yaml, metrics/*.csv and final_eval.json, and only
figure 6 loads a checkpoint to fly a few greedy paths. Whatever the runs cannot give is
skipped with its reason in index.md, and the files of a skipped item left by an earlier report
are removed, so the folder always matches its index.
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime, timezone
from functools import cache
from pathlib import Path

from uavtl_cli.io import atomic_write_text
from uavtl_cli.report import figures as F
from uavtl_cli.report import tables as T
from uavtl_cli.report.collect import RunInfo, Skip, collect_runs, default_d_th
from uavtl_cli.report.formats import write_table

TABLE_SUFFIXES = (".md", ".csv", ".tex", ".json")


def default_out(paths: list[Path]) -> Path:
    """WORKDIR/report when the arguments are one work directory (or its runs/), else ./report."""
    if len(paths) == 1:
        p = Path(paths[0])
        if (p / "runs").is_dir() and not (p / "config.yaml").is_file():
            return p / "report"
        if p.name == "runs" and p.is_dir() and not (p / "config.yaml").is_file():
            return p.parent / "report"
    return Path("report")


def write_report(
    paths: list[Path], out: Path, workdir: Path | None = None, *, quiet: bool = False
) -> dict:
    """Write ``out``/figures/*.png, ``out``/tables/*.{md,csv,tex,json} and ``out``/index.md.

    ``paths``: run folders, ``runs/`` folders or work directories. ``workdir``: where city maps
    are looked up (built if missing) for figure 6 when a run is not inside a work directory.
    Returns {"out", "index", "figures": {name: path}, "tables": {name: [paths]},
    "skipped": {name: reason}, "notes": [...], "runs": [names]}.
    Raises BadInputError for a path that is neither a run nor holds runs, or no runs at all.
    """
    from uavtl_cli.progress import progress_bar

    out = Path(out)
    runs, workdirs, notes = collect_runs([Path(p) for p in paths])
    workdir = Path(workdir) if workdir is not None else (workdirs[0] if workdirs else None)
    d_th_of = cache(lambda env: default_d_th(env, runs))
    fig_dir, tab_dir = out / "figures", out / "tables"
    result: dict = {
        "out": out,
        "figures": {},
        "tables": {},
        "skipped": {},
        "notes": notes,
        "runs": [r.name for r in runs],
    }

    with progress_bar(quiet) as progress:
        figure_steps: list[tuple[str, Callable[[Path], Path]]] = [
            ("fig1_success_vs_episode", lambda p: F.fig_success_curves(runs, p, d_th_of)),
            ("fig2_training_failures", lambda p: F.fig_training_failures(runs, p, d_th_of)),
            ("fig3_return_vs_episode", lambda p: F.fig_return_curves(runs, p, d_th_of)),
            ("fig4_dth_effect", lambda p: F.fig_dth_effect(runs, p)),
            ("fig5_transfer_success", lambda p: F.fig_transfer_curves(runs, p, d_th_of)),
            (
                "fig6_radio_maps_highrise",
                lambda p: F.fig_radio_maps(runs, p, d_th_of, workdir, notes, progress),
            ),
        ]
        task = progress.add_task("report", total=len(figure_steps) + 4)
        for name, draw in figure_steps:
            progress.update(task, description=f"report: {name}")
            path = fig_dir / f"{name}.png"
            try:
                result["figures"][name] = draw(path)
            except Skip as exc:
                result["skipped"][name] = str(exc)
                path.unlink(missing_ok=True)
            progress.advance(task)
        try:
            transfer: tuple | str = T.transfer_rows(runs, notes)  # (pairs, summary)
        except Skip as exc:
            transfer = str(exc)
        for name, build in (
            ("final_success", lambda: _final_table(runs, tab_dir)),
            ("transfer", lambda: _transfer_tables(transfer, tab_dir)),
            ("ablations", lambda: _ablation_table(runs, tab_dir, notes)),
            ("claims", lambda: _claims_table(runs, transfer, tab_dir, d_th_of)),
        ):
            progress.update(task, description=f"report: {name} table")
            for stem, written in build().items():
                if isinstance(written, str):
                    result["skipped"][stem] = written
                    for suffix in TABLE_SUFFIXES:
                        (tab_dir / f"{stem}{suffix}").unlink(missing_ok=True)
                else:
                    result["tables"][stem] = written
            progress.advance(task)
    result["index"] = atomic_write_text(out / "index.md", index_markdown(result, runs, d_th_of))
    return result


def _final_table(runs: list[RunInfo], tab_dir: Path) -> dict:
    rows = T.final_success_rows(runs)
    if not rows:
        return {"final_success": "no finished run (every run lacks final_eval.json)"}
    paths = write_table(
        rows, T.FINAL_COLUMNS, tab_dir, "final_success", "Final success (mean ± SD over seeds)"
    )
    return {"final_success": paths}


def _claims_table(runs: list[RunInfo], transfer: tuple | str, tab_dir: Path, d_th_of) -> dict:
    from uavtl_cli.report.claims import CLAIM_COLUMNS, claim_rows

    pairs, summary = ([], []) if isinstance(transfer, str) else transfer
    rows = claim_rows(T.final_success_rows(runs), summary, d_th_of, pairs)
    if not rows:
        return {"claims": "no pair of robust and dueling teachers and no transfer run"}
    caption = "The paper's claims: the evidence and whether each holds here"
    return {"claims": write_table(rows, CLAIM_COLUMNS, tab_dir, "claims", caption)}


def _transfer_tables(transfer: tuple | str, tab_dir: Path) -> dict:
    if isinstance(transfer, str):  # why there is no transfer table
        return {"transfer_metrics": transfer, "transfer_pairs": transfer}
    pairs, summary = transfer
    return {
        "transfer_metrics": write_table(
            summary,
            T.transfer_columns(summary, per_seed=False),
            tab_dir,
            "transfer_metrics",
            f"Transfer metrics against scratch (threshold {T.TRANSFER_THRESHOLD}), "
            "mean ± SD over seeds",
        ),
        "transfer_pairs": write_table(
            pairs,
            T.transfer_columns(pairs, per_seed=True),
            tab_dir,
            "transfer_pairs",
            "Transfer metrics per seed",
        ),
    }


def _ablation_table(runs: list[RunInfo], tab_dir: Path, notes: list[str]) -> dict:
    try:
        rows = T.ablation_rows(runs, notes)
    except Skip as exc:
        return {"ablations": str(exc)}
    return {
        "ablations": write_table(
            rows, T.ABLATION_COLUMNS, tab_dir, "ablations", "Transfer ablations (final success)"
        )
    }


def index_markdown(result: dict, runs: list[RunInfo], d_th_of) -> str:
    """index.md: one line per figure and table (what it shows, or why it was skipped), the
    notes and the runs it was built from."""
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    kinds = {k: sum(r.kind == k for r in runs) for k in ("teacher", "scratch", "transfer")}
    envs = sorted({r.env for r in runs})
    lines = [
        "# uavtl report",
        "",
        f"Built {stamp} from {len(runs)} runs ({kinds['teacher']} teachers, "
        f"{kinds['scratch']} scratch, {kinds['transfer']} transfer); default d_th per "
        "environment: " + ", ".join(f"{e} {d_th_of(e)}" for e in envs) + ".",
        "Mean ± SD are over the runs (seeds) of a group; SD is the sample SD.",
        "",
        "## Figures",
        "",
    ]
    for name, what in F.FIGURES.items():
        if name in result["figures"]:
            lines.append(f"- [figures/{name}.png](figures/{name}.png): {what}.")
        else:
            lines.append(f"- {name}: skipped: {result['skipped'].get(name, 'not built')}.")
    lines += ["", "## Tables", ""]
    for name, what in T.TABLES.items():
        if name in result["tables"]:
            files = ", ".join(f"[{s[1:]}](tables/{name}{s})" for s in TABLE_SUFFIXES)
            lines.append(f"- tables/{name} ({files}): {what}.")
        else:
            lines.append(f"- {name}: skipped: {result['skipped'].get(name, 'not built')}.")
    claims = result["tables"].get("claims")
    if claims:
        from uavtl_cli.report.claims import CLAIMS

        lines += ["", "## The paper's claims here", ""]
        lines += [f"- `{k}`: {v}." for k, v in CLAIMS.items()]
        lines += ["", Path(claims[2]).read_text(encoding="utf-8").rstrip()]
    if result["notes"]:
        lines += ["", "## Notes", ""]
        lines += [f"- {n}" for n in result["notes"]]
    lines += [
        "",
        "## Runs",
        "",
        "| run | env | band | kind | algo | teacher | variant | d_th | seed | finished |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(runs, key=lambda r: (r.env, r.band, r.kind, r.algo, r.d_th, r.seed, r.name)):
        teacher = f"{r.teacher} ({r.teacher_algo})" if r.teacher else "-"
        lines.append(
            f"| {r.name} | {r.env} | {r.band} | {r.kind} | {r.algo} | {teacher} | {r.ablation} "
            f"| {r.d_th} | {r.seed} | {'yes' if r.finished else 'no'} |"
        )
    return "\n".join(lines) + "\n"
