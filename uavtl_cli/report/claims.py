"""The paper's claims, checked against the report's own tables (one row per claim and city).

Why: a reader of a reproduction wants to know, claim by claim, whether it holds here, with the
numbers that decide it; computing that from the same rows as the other tables keeps the
verdict and the evidence in step. The bars are the issues' (transfer: time-to-threshold ratio
>= 5 and an asymptote within 0.02 of scratch); a verdict needs both sides measured. The safety
claims' verdicts compare the means over seeds, as the issues state them; their evidence adds
Fisher's exact test of the over-budget counts summed over seeds (budget_test.py), so that a
reader can tell a difference of a few episodes from a real one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from uavtl_cli.evaluation.budget_test import over_budget_test, p_value_text
from uavtl_cli.report.collect import FULL
from uavtl_cli.report.formats import with_bound
from uavtl_cli.report.tables import TRANSFER_GROUP_IDS

TIME_RATIO_BAR = 5.0  # transfer target: the learner needs <= 1/5 of scratch's episodes
ASYMPTOTE_SLACK = 0.02  # transfer target: final transferred success >= scratch final - 0.02

CLAIMS = {
    "robust_success": "robust DDQN beats Dueling DDQN in final success at sub6",
    "robust_safety": "robust DDQN exceeds the failure budget in fewer training episodes",
    "transfer_speed": "transfer reaches 0.9 x the scratch asymptote in <= 1/5 of the episodes "
    "and ends within 0.02 of it",
    "transfer_safety": "transfer exceeds the failure budget in fewer training episodes than "
    "scratch",
    "robust_teacher": "the robust teacher transfers at least as well as the dueling teacher "
    "(final success, then area under the curve)",
}

CLAIM_COLUMNS = [
    ("claim", "claim", "{}"),
    ("env", "env", "{}"),
    ("seeds", "seeds", "{}"),
    ("evidence", "evidence", "{}"),
    ("holds", "holds", "{}"),
]


def _pm(row: dict, key: str, fmt: str = "{:.3f}") -> str:
    mean, sd, n = row.get(f"{key}_mean"), row.get(f"{key}_sd"), row.get(f"{key}_n", 0)
    if mean is None:
        return "-"
    text = fmt.format(mean)
    return with_bound(
        row, key, text + (f" ± {fmt.format(sd)}" if sd is not None and n and n >= 2 else "")
    )


def _pooled_text(p_lower, p_two_sided, a: tuple[int, int], b: tuple[int, int], first: str) -> str:
    """'; pooled 116 / 15000 vs 94 / 15000 episodes, p (TL lower) 0.94, two-sided 0.15', or ''
    for rows made before the counts existed."""
    if p_lower is None:
        return ""
    return (
        f"; pooled {a[0]} / {a[1]} vs {b[0]} / {b[1]} episodes, "
        f"Fisher's exact {p_value_text(p_lower, p_two_sided, first)}"
    )


def _teacher_test(rob: dict, due: dict) -> str:
    """The robust-safety evidence's pooled test of the teachers' summed over-budget counts."""
    key = "train_violation"
    counts = [(r.get(f"{key}_total"), r.get(f"{key}_episodes_total")) for r in (rob, due)]
    if any(c is None or n is None for c, n in counts):
        return ""
    test = over_budget_test(*counts[0], *counts[1])
    if test is None:
        return ""
    return _pooled_text(test["p_lower"], test["p_two_sided"], counts[0], counts[1], "robust")


def _verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("yes" if ok else "no")


def _less(a: float | None, b: float | None) -> bool | None:
    return None if a is None or b is None else a < b


def time_point_met(pair: dict) -> bool | None:
    """The transfer target's time point for one (transfer, scratch) pair: TL reaches the level in at
    most 1/5 of scratch's episodes. A TL run already at the level before any training meets it
    whenever scratch is not (docs/transfer-metrics.md): its ratio is then only a lower bound,
    set by the evaluation grid. None when either run never reaches the level."""
    tl, sc = pair.get("tl_time_to_threshold"), pair.get("scratch_time_to_threshold")
    if tl is None or sc is None:
        return None
    if tl == 0:
        return sc > 0
    ratio = pair.get("time_to_threshold_ratio")
    return sc > 0 and ratio is not None and ratio >= TIME_RATIO_BAR


def _same_group(pair: dict, summary_row: dict) -> bool:
    return all(pair.get(k) == summary_row.get(k) for k in TRANSFER_GROUP_IDS)


def claim_rows(
    final_rows: list[dict],
    transfer_summary: list[dict],
    d_th_of: Callable[[str], int],
    transfer_pairs: Sequence[dict] = (),
) -> list[dict]:
    """One row per (claim, env) that the runs can speak to. The transfer-speed verdict is
    taken pair by pair (``transfer_pairs``, one row per seed): a mean of ratios that are
    partly bounds would not say whether each seed met the bar."""
    rows: list[dict] = []

    def add(claim: str, env: str, seeds: str, evidence: str, ok: bool | None) -> None:
        rows.append(
            {
                "claim": claim,
                "env": env,
                "seeds": seeds,
                "evidence": evidence,
                "holds": _verdict(ok),
                "statement": CLAIMS[claim],
            }
        )

    teachers = {
        (r["env"], r["algo"]): r
        for r in final_rows
        if r["band"] == "sub6" and r["kind"] == "teacher" and r["d_th"] == d_th_of(r["env"])
    }
    for env in sorted({e for e, _ in teachers}):
        rob, due = teachers.get((env, "robust")), teachers.get((env, "dueling"))
        if not (rob and due):
            continue
        seeds = f"{rob['n_seeds']} / {due['n_seeds']}"
        add(
            "robust_success",
            env,
            seeds,
            f"success {_pm(rob, 'success_rate')} vs {_pm(due, 'success_rate')}",
            _less(due.get("success_rate_mean"), rob.get("success_rate_mean")),
        )
        add(
            "robust_safety",
            env,
            seeds,
            f"over-budget share {_pm(rob, 'train_violation')} vs {_pm(due, 'train_violation')}"
            + _teacher_test(rob, due),
            _less(rob.get("train_violation_mean"), due.get("train_violation_mean")),
        )

    full = [
        r for r in transfer_summary if r.get("ablation") == FULL and r["d_th"] == d_th_of(r["env"])
    ]
    for r in sorted(full, key=lambda r: (r["env"], str(r.get("teacher_algo")))):
        env, teacher, n = r["env"], r.get("teacher_algo"), r.get("n_seeds")
        gain = r.get("asymptotic_gain_mean")
        pairs = [p for p in transfer_pairs if _same_group(p, r)]
        met = [time_point_met(p) for p in pairs]
        at_start = sum(p.get("tl_time_to_threshold") == 0 for p in pairs)
        reached = sum(m is not None for m in met)
        ok = None
        if gain is not None and pairs:
            ok = all(met) and len(pairs) == n and gain >= -ASYMPTOTE_SLACK
        add(
            "transfer_speed",
            f"{env} ({teacher} teacher)",
            str(n),
            f"time point met in {sum(bool(m) for m in met)} of {len(pairs)} seeds"
            + (f" ({at_start} at the level before training)" if at_start else "")
            + (f" ({reached} of {len(pairs)} reached the level)" if reached != len(pairs) else "")
            + f", time ratio {_pm(r, 'time_to_threshold_ratio', '{:.2f}')}"
            + f", asymptotic gain {_pm(r, 'asymptotic_gain', '{:+.3f}')}",
            ok,
        )
        add(
            "transfer_safety",
            f"{env} ({teacher} teacher)",
            str(n),
            f"over-budget share {_pm(r, 'tl_violation_share')} (TL) vs "
            f"{_pm(r, 'scratch_violation_share')} (scratch)"
            + _pooled_text(
                r.get("pooled_violation_p_lower"),
                r.get("pooled_violation_p_two_sided"),
                (r.get("tl_violation_episodes_total"), r.get("tl_episodes_total")),
                (r.get("scratch_violation_episodes_total"), r.get("scratch_episodes_total")),
                "TL",
            ),
            _less(r.get("tl_violation_share_mean"), r.get("scratch_violation_share_mean")),
        )
    by_teacher = {(r["env"], r.get("teacher_algo")): r for r in full}
    for env in sorted({e for e, _ in by_teacher}):
        rob, due = by_teacher.get((env, "robust")), by_teacher.get((env, "dueling"))
        if not (rob and due):
            continue
        a, b = rob.get("tl_final_success_mean"), due.get("tl_final_success_mean")
        ok = None if a is None or b is None else a >= b
        add(
            "robust_teacher",
            env,
            f"{rob.get('n_seeds')} / {due.get('n_seeds')}",
            f"transferred success {_pm(rob, 'tl_final_success')} vs "
            f"{_pm(due, 'tl_final_success')}, area {_pm(rob, 'tl_area')} vs {_pm(due, 'tl_area')}",
            ok,
        )
    order = list(CLAIMS)
    return sorted(rows, key=lambda r: order.index(r["claim"]))  # stable: cities stay sorted


__all__ = ["CLAIMS", "CLAIM_COLUMNS", "claim_rows", "time_point_met"]
