"""Report tables over seeds: final success, transfer metrics and ablations.

Each table is a list of flat rows (numbers stay numbers: ``X_mean`` and ``X_sd``), written by
report/formats.py as JSON (``{"rows": [...]}``), CSV, Markdown and LaTeX (booktabs); the
Markdown and LaTeX cells show ``mean ± SD`` over seeds (the mean alone for a single seed).
(One module past 400 lines: the three tables share their grouping and pairing rules.)
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable

import numpy as np

from uavtl_cli.errors import UavtlError
from uavtl_cli.report.collect import (
    FULL,
    NO_ABLATION,
    RunInfo,
    Skip,
    flatten,
    group_runs,
    mean_sd,
    sort_key,
)
from uavtl_cli.report.formats import Column

TABLES = {
    "final_success": "final evaluation (final_eval.json) by environment, band, kind and "
    "algorithm: success, normalised success, violation rate, mean steps and the training "
    "over-budget share (mean of episodes.csv violation), mean ± SD over seeds",
    "transfer_metrics": "transfer metrics (jumpstart, time to threshold 0.9, asymptotic "
    "success, area ratio, ...) of each transfer configuration against its scratch baseline, "
    "mean ± SD over seeds",
    "transfer_pairs": "the same transfer metrics per seed, one row per (transfer run, scratch "
    "run) pair",
    "ablations": "transfer runs with weight transfer, advice or prefill switched off (or advice "
    "limited to the first N episodes) next to the full transfer run of the same env, teacher "
    "and seed (final evaluation, and the training over-budget share)",
    "claims": "the paper's claims (robust beats dueling; robust is safer in training; transfer "
    "is faster and safer; the robust teacher transfers better), per city: the numbers that "
    "decide each and whether it holds here (uavtl_cli/report/claims.py)",
}

TRANSFER_THRESHOLD = 0.9

_ID_COLUMNS: list[Column] = [
    ("env", "env", "{}"),
    ("band", "band", "{}"),
    ("kind", "kind", "{}"),
    ("algo", "algo", "{}"),
    ("teacher_algo", "teacher", "{}"),
    ("d_th", "d_th", "{}"),
]


def _add_bounds(row: dict, key: str, group: list[dict]) -> None:
    """``KEY_bound`` and ``KEY_bounds`` of a row over seeds from its pairs' ``KEY_bound``."""
    kinds = [p.get(f"{key}_bound") for p in group if _is_number(p.get(key))]
    marked = [k for k in kinds if k]
    row[f"{key}_bounds"] = len(marked)
    row[f"{key}_bound"] = marked[0] if marked and len(set(marked)) == 1 else None


def _add_stats(row: dict, key: str, values) -> None:
    mean, sd, n = mean_sd(values)
    row[f"{key}_mean"], row[f"{key}_sd"], row[f"{key}_n"] = mean, sd, n


def training_violation(r: RunInfo) -> float | None:
    """Share of training episodes over the failure budget (mean of episodes.csv violation)."""
    over, episodes = training_violation_counts(r)
    return over / episodes if episodes else None


def training_violation_counts(r: RunInfo) -> tuple[int, int]:
    """(episodes over the failure budget, episodes logged) of one run's training."""
    v = r.episodes.get("violation")
    if v is None or not len(v):
        return 0, 0
    v = v[~np.isnan(v)]
    return int(np.count_nonzero(v)), len(v)


def _add_pooled_counts(row: dict, key: str, counts) -> None:
    """KEY_total and KEY_episodes_total: the group's counts summed over seeds, which the
    claims' pooled test (budget_test.py) reads."""
    counts = list(counts)
    row[f"{key}_total"] = sum(c for c, _ in counts)
    row[f"{key}_episodes_total"] = sum(n for _, n in counts)


FINAL_METRICS = [
    ("success_rate", "success", "{:.3f}"),
    ("normalized_success", "normalised", "{:.3f}"),
    ("violation_rate", "violations (eval)", "{:.3f}"),
    ("mean_steps", "mean steps", "{:.1f}"),
    ("train_violation", "over budget (training)", "{:.3f}"),
]


def final_success_rows(runs: list[RunInfo]) -> list[dict]:
    """One row per group of finished runs (full transfer runs included; ablations apart)."""
    rows = []
    done = [r for r in runs if r.finished and r.ablation in (NO_ABLATION, FULL)]
    for key, group in group_runs(done).items():
        env, band, kind, algo, teacher_algo, d_th, _ = key
        row = {
            "env": env,
            "band": band,
            "kind": kind,
            "algo": algo,
            "teacher_algo": None if teacher_algo == "-" else teacher_algo,
            "d_th": d_th,
            "n_seeds": len(group),
            "seeds": sorted(r.seed for r in group),
            "runs": [r.name for r in group],
        }
        for metric, _, _ in FINAL_METRICS:
            if metric == "train_violation":
                _add_stats(row, metric, [training_violation(r) for r in group])
                _add_pooled_counts(row, metric, [training_violation_counts(r) for r in group])
            else:
                _add_stats(row, metric, [r.final.get(metric) for r in group])
        rows.append(row)
    return rows


FINAL_COLUMNS: list[Column] = [
    *_ID_COLUMNS,
    ("n_seeds", "seeds", "{}"),
    *[(f"{k}*", h, f) for k, h, f in FINAL_METRICS],
]


def _scratch_for(t: RunInfo, runs: list[RunInfo]) -> list[RunInfo]:
    return sorted(
        (
            r
            for r in runs
            if r.kind == "scratch"
            and (r.env, r.band, r.algo, r.seed, r.d_th) == (t.env, t.band, t.algo, t.seed, t.d_th)
        ),
        key=lambda r: (not r.finished, r.name),
    )


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def transfer_rows(
    runs: list[RunInfo], notes: list[str], compare: Callable | None = None
) -> tuple[list[dict], list[dict]]:
    """(per-seed pair rows, rows over seeds) of ``compare_runs(tl, scratch, threshold=0.9)``."""
    transfers = [r for r in runs if r.kind == "transfer"]
    if not transfers:
        raise Skip("no transfer runs")
    if compare is None:
        try:
            from uavtl_cli.transfer.metrics import compare_runs as compare
        except ImportError as exc:
            raise Skip(f"uavtl_cli.transfer.metrics is not available ({exc})") from None
    pairs = []
    for t in sorted(transfers, key=lambda r: r.name):
        scratch = _scratch_for(t, runs)
        if not scratch:
            notes.append(
                f"transfer run {t.name}: no scratch run of the same env, band, algo, seed and "
                f"d_th ({t.env}, {t.band}, {t.algo}, seed {t.seed}, d_th {t.d_th}) to compare with"
            )
            continue
        metrics = None
        for s in scratch:  # finished first, then by name; the next one if a run cannot be read
            try:
                metrics = compare(t.run, s.run, threshold=TRANSFER_THRESHOLD)
                break
            except UavtlError as exc:
                notes.append(f"transfer run {t.name} vs {s.name}: {exc}")
        if metrics is None:
            continue
        pair = {
            "env": t.env,
            "band": t.band,
            "algo": t.algo,
            "teacher_algo": t.teacher_algo,
            "ablation": t.ablation,
            "d_th": t.d_th,
            "seed": t.seed,
            "run": t.name,
            "scratch_run": s.name,
        }
        pair.update({k: v for k, v in flatten(dict(metrics)).items() if k not in pair})
        notes.extend(f"transfer run {t.name} vs {s.name}: {w}" for w in pair.get("warnings", []))
        pairs.append(pair)
    if not pairs:
        raise Skip(
            "no transfer run could be paired with a scratch run (same env, band, algo, seed, d_th)"
        )
    metric_keys = [
        k
        for k in dict.fromkeys(k for p in pairs for k in p)
        if k not in _PAIR_IDS
        and k not in _PER_PAIR_ONLY
        and any(_is_number(p.get(k)) for p in pairs)
    ]
    buckets: dict[tuple, list[dict]] = defaultdict(list)
    for p in pairs:
        buckets[tuple(p[k] for k in TRANSFER_GROUP_IDS)].append(p)
    summary = []
    for key, group in sorted(buckets.items(), key=lambda kv: sort_key(kv[0])):
        row = dict(zip(TRANSFER_GROUP_IDS, key, strict=True))
        row["n_seeds"] = len(group)
        row["runs"] = [p["run"] for p in group]
        for k in metric_keys:
            _add_stats(row, k, [float(p[k]) if _is_number(p.get(k)) else None for p in group])
            if any(f"{k}_bound" in p for p in group):
                _add_bounds(row, k, group)
        _add_pooled_test(row, group)
        summary.append(row)
    return pairs, summary


# a mean of p-values over seeds means nothing: the rows over seeds test the summed counts;
# nor does a mean of interval bounds (the per-pair intervals of the start stay in the pairs)
_PER_PAIR_ONLY = (
    "violation_p_lower",
    "violation_p_two_sided",
    "tl_start_normalized_low",
    "tl_start_normalized_high",
    "scratch_start_normalized_low",
    "scratch_start_normalized_high",
)


def _add_pooled_test(row: dict, group: list[dict]) -> None:
    """The over-budget counts of the group's pairs summed over seeds, and Fisher's exact test
    of the sums (TL lower than scratch?), for the transfer-safety claim."""
    from uavtl_cli.evaluation.budget_test import over_budget_test

    keys = (
        "tl_violation_episodes",
        "tl_episodes",
        "scratch_violation_episodes",
        "scratch_episodes",
    )
    if not all(_is_number(p.get(k)) for p in group for k in keys):
        return  # pairs made before the counts existed
    totals = [int(sum(p[k] for p in group)) for k in keys]
    row.update({f"{k}_total": t for k, t in zip(keys, totals, strict=True)})
    test = over_budget_test(*totals)
    row["pooled_violation_p_lower"] = None if test is None else test["p_lower"]
    row["pooled_violation_p_two_sided"] = None if test is None else test["p_two_sided"]


# what makes transfer pairs one row over seeds (the claims judge each group pair by pair)
TRANSFER_GROUP_IDS = ("env", "band", "algo", "teacher_algo", "ablation", "d_th")
_PAIR_IDS = (*TRANSFER_GROUP_IDS, "seed", "run", "scratch_run")


# The metrics of compare_runs shown in the Markdown and LaTeX tables (JSON and CSV keep all).
TRANSFER_SHOWN: list[Column] = [
    ("jumpstart", "jumpstart", "{:+.3f}"),
    ("tl_start_normalized", "TL at episode 0 (normalised)", "{:.3f}"),
    ("tl_final_success", "final (TL)", "{:.3f}"),
    ("scratch_final_success", "final (scratch)", "{:.3f}"),
    ("asymptotic_gain", "asymptotic gain", "{:+.3f}"),
    ("tl_time_to_threshold", f"episodes to {TRANSFER_THRESHOLD:g} (TL)", "{:.0f}"),
    ("scratch_time_to_threshold", f"episodes to {TRANSFER_THRESHOLD:g} (scratch)", "{:.0f}"),
    ("time_to_threshold_ratio", "time ratio", "{:.2f}"),
    ("tl_area", "area (TL)", "{:.3f}"),
    ("scratch_area", "area (scratch)", "{:.3f}"),
    ("transfer_ratio", "transfer ratio", "{:.2f}"),
    ("tl_violation_share", "over budget (TL)", "{:.4f}"),
    ("scratch_violation_share", "over budget (scratch)", "{:.4f}"),
    ("violation_p_lower", "p (TL safer)", "{:.3g}"),
    ("tl_teacher_share", "teacher share", "{:.3f}"),
]
# over seeds, Fisher's exact test of the summed counts stands for the per-pair p-values
POOLED_SHOWN: Column = ("pooled_violation_p_lower", "p (TL safer, pooled)", "{:.3g}")


def transfer_columns(rows: list[dict], per_seed: bool) -> list[Column]:
    """The shown metrics that the rows have (every numeric one if none of them)."""
    ids: list[Column] = [
        ("env", "env", "{}"),
        ("algo", "algo", "{}"),
        ("teacher_algo", "teacher", "{}"),
        ("ablation", "variant", "{}"),
        ("d_th", "d_th", "{}"),
    ]
    present = set(k for r in rows for k in r)
    if per_seed:
        shown = [c for c in TRANSFER_SHOWN if c[0] in present]
        if not shown:
            keys = [
                k
                for k in dict.fromkeys(k for r in rows for k in r)
                if k not in _PAIR_IDS and any(_is_number(r.get(k)) for r in rows)
            ]
            shown = [(k, k, "{}") for k in keys]
        return [
            *ids,
            ("seed", "seed", "{}"),
            ("run", "run", "{}"),
            ("scratch_run", "scratch", "{}"),
            *shown,
        ]
    shown = [(f"{k}*", h, f) for k, h, f in TRANSFER_SHOWN if f"{k}_mean" in present]
    if POOLED_SHOWN[0] in present:
        shown.append(POOLED_SHOWN)
    if not shown:
        keys = [
            k[: -len("_mean")]
            for k in dict.fromkeys(k for r in rows for k in r)
            if k.endswith("_mean")
        ]
        shown = [(f"{k}*", k, "{:.3f}") for k in keys]
    return [*ids, ("n_seeds", "seeds", "{}"), *shown]


ABLATION_METRICS = ("success_rate", "normalized_success", "violation_rate")


def _full_for(a: RunInfo, runs: list[RunInfo]) -> RunInfo | None:
    same = [
        r
        for r in runs
        if r.kind == "transfer"
        and r.ablation == FULL
        and r.finished
        and (r.env, r.band, r.algo, r.teacher_algo, r.d_th, r.seed)
        == (a.env, a.band, a.algo, a.teacher_algo, a.d_th, a.seed)
    ]
    same.sort(key=lambda r: (r.teacher != a.teacher, r.name))
    return same[0] if same else None


def ablation_rows(runs: list[RunInfo], notes: list[str]) -> list[dict]:
    """Per ablation variant, over seeds: its final metrics next to the full transfer run's on
    the same seeds, and the paired difference (variant - full)."""
    ablations = [r for r in runs if r.kind == "transfer" and r.ablation not in (FULL, NO_ABLATION)]
    if not ablations:
        raise Skip(
            "no ablation runs (transfer runs with weights, advice, prefill or teacher_transitions "
            "off)"
        )
    pairs: dict[tuple, list[tuple[RunInfo, RunInfo]]] = defaultdict(list)
    for a in sorted(ablations, key=lambda r: r.name):
        if not a.finished:
            continue  # already listed among the unfinished runs
        full = _full_for(a, runs)
        if full is None:
            notes.append(
                f"ablation run {a.name}: no finished full transfer run of the same env, "
                f"teacher, algo, d_th and seed {a.seed}"
            )
            continue
        pairs[(a.env, a.band, a.algo, a.teacher_algo, a.d_th, a.ablation)].append((a, full))
    if not pairs:
        raise Skip("no finished ablation run has a finished full transfer run to compare with")
    rows = []
    for key, group in sorted(pairs.items(), key=lambda kv: sort_key(kv[0])):
        env, band, algo, teacher_algo, d_th, ablation = key
        row = {
            "env": env,
            "band": band,
            "algo": algo,
            "teacher_algo": teacher_algo,
            "d_th": d_th,
            "ablation": ablation,
            "n_seeds": len(group),
            "seeds": sorted(a.seed for a, _ in group),
            "runs": [a.name for a, _ in group],
            "full_runs": [f.name for _, f in group],
        }
        for m in ABLATION_METRICS:
            _add_stats(row, m, [a.final.get(m) for a, _ in group])
            _add_stats(row, f"full_{m}", [f.final.get(m) for _, f in group])
            diffs = [
                a.final[m] - f.final[m]
                if a.final.get(m) is not None and f.final.get(m) is not None
                else None
                for a, f in group
            ]
            _add_stats(row, f"delta_{m}", diffs)
        # the safety a variant costs or buys in training (the transfer target's over-budget point)
        _add_stats(row, "train_violation", [training_violation(a) for a, _ in group])
        _add_stats(row, "full_train_violation", [training_violation(f) for _, f in group])
        rows.append(row)
    return rows


ABLATION_COLUMNS: list[Column] = [
    ("env", "env", "{}"),
    ("algo", "algo", "{}"),
    ("teacher_algo", "teacher", "{}"),
    ("d_th", "d_th", "{}"),
    ("ablation", "variant", "{}"),
    ("n_seeds", "seeds", "{}"),
    ("success_rate*", "success", "{:.3f}"),
    ("full_success_rate*", "success (full)", "{:.3f}"),
    ("delta_success_rate*", "difference", "{:+.3f}"),
    ("normalized_success*", "normalised", "{:.3f}"),
    ("full_normalized_success*", "normalised (full)", "{:.3f}"),
    ("violation_rate*", "violations", "{:.3f}"),
    ("full_violation_rate*", "violations (full)", "{:.3f}"),
    ("train_violation*", "over budget (training)", "{:.3f}"),
    ("full_train_violation*", "over budget (training, full)", "{:.3f}"),
]
