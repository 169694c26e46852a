"""Transfer metrics (Taylor and Stone 2009; docs/model.md, section 11) of a transferred run against
a scratch run.

Both runs are read from their folders only (no rollouts), so a comparison is cheap and can be
redone while the runs train. The curves are the periodic greedy evaluations of
``metrics/evals.csv`` (episode 0 and every ``eval_every`` episodes, on the same fixed starts):

- **jumpstart**: success (and normalised success) of the TL run at its first evaluation
  (episode 0, before any training), and TL minus scratch at that point; each run's normalised
  success there also gets a 95 % Wilson interval over its ``eval_starts`` starts (divided by
  the oracle's success on the same starts, which is fixed: the oracle is deterministic; and
  capped at 1, since its exact search solves every start any policy can), because the first
  evaluation flies 100 starts by default and a jumpstart near 0.5 is decided by a few of them;
- **asymptotic success**: each run's final success, ``final_eval.json`` ``success_rate`` when
  the run has finished, else its last periodic evaluation (``*_final_source`` says which), and
  TL minus scratch;
- **time to threshold**: the level is ``threshold`` x the scratch run's final success; each
  run's time is the first evaluated episode whose success_rate >= level (1e-9 tolerance for
  rounding; None if never). The ratio is scratch time / TL time, where a time of 0 (reached
  at the first evaluation) counts as that run's first evaluation interval, so the ratio stays
  finite for JSON; it is then a bound (>= when only TL starts above the level). None when
  either run never reaches the level;
- **area under the success curve**: trapezoid rule over the evaluated episodes divided by the
  span (last - first evaluated episode), i.e. the mean success over training (a single
  evaluation: its value); **transfer ratio** = area TL / area scratch (None if the scratch
  area is 0);
- **training shares**: mean of episodes.csv ``violation`` (episodes over the failure budget)
  per run, mean of ``teacher_share`` (per episode, unweighted by steps) of the TL run; the
  over-budget counts, with Fisher's exact test of whether TL's rate is lower than scratch's
  (one-sided) or differs from it (two-sided; budget_test.py says what the test covers).

Runs of a different env or band are not comparable (BadInputError); other differences (the
evaluation settings, the city, the episode count, an unfinished run) go into the row's
``warnings``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from uavtl_cli.errors import BadInputError
from uavtl_cli.evaluation.budget_test import over_budget_test
from uavtl_cli.evaluation.metrics import finite_or_none, normalized_interval
from uavtl_cli.training.runs import RunDir

TOLERANCE = 1e-9  # 0.9 * 0.8 = 0.7200000000000001: a success of 0.72 reaches that level

# Config keys whose difference makes the curves measured differently (section, key).
_EVAL_KEYS = [
    ("scenario", "evaluation"),
    ("scenario", "mission"),
    ("training", "eval_every"),
    ("training", "eval_starts"),
    ("training", "final_eval_episodes"),
]


# -- reading run folders -------------------------------------------------------------------
def _read_csv(path: Path, columns: list[str]) -> dict[str, np.ndarray]:
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [c for c in columns if c not in (reader.fieldnames or [])]
            if missing:
                raise BadInputError(f"{path}: missing column(s) {', '.join(missing)}")
            rows = list(reader)
        return {c: np.array([float(r[c]) for r in rows], dtype=float) for c in columns}
    except (OSError, ValueError, TypeError) as exc:
        raise BadInputError(f"{path}: unreadable ({exc})") from None


def read_eval_curve(run: RunDir) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(episodes, success_rate, normalized_success) of the periodic evaluations, by episode;
    a missing normalised value (oracle solved nothing) is NaN."""
    if not run.evals_csv.is_file():
        raise BadInputError(f"run '{run.name}' has no periodic evaluations ({run.evals_csv})")
    cols = _read_csv(run.evals_csv, ["episode", "success_rate", "normalized_success"])
    if len(cols["episode"]) == 0:
        raise BadInputError(f"run '{run.name}' has no periodic evaluations yet ({run.evals_csv})")
    if not np.isfinite(cols["success_rate"]).all():
        raise BadInputError(f"{run.evals_csv}: success_rate must be finite")
    order = np.argsort(cols["episode"], kind="stable")
    return (
        cols["episode"][order].astype(np.int64),
        cols["success_rate"][order],
        cols["normalized_success"][order],
    )


def start_interval(run: RunDir, cfg: dict) -> tuple[float, float] | None:
    """95 % Wilson interval of the normalised success at the first periodic evaluation: the
    successes among the run's evaluation starts, over the oracle's success on those starts.
    None when the run's config or evals.csv cannot say how many starts there were (runs made
    before the oracle column, an oracle that solved none, a rate that is not a whole count)."""
    starts = _get(cfg, "training", "eval_starts")
    if not isinstance(starts, int) or starts <= 0:
        return None
    evaluation = _get(cfg, "scenario", "evaluation")
    pool = evaluation.get("episodes") if isinstance(evaluation, dict) else None
    n = min(starts, pool) if isinstance(pool, int) and pool > 0 else starts  # loop.py's slice
    try:
        cols = _read_csv(run.evals_csv, ["episode", "success_rate", "oracle_success_rate"])
    except BadInputError:
        return None
    if len(cols["episode"]) == 0:
        return None
    first = int(np.argmin(cols["episode"]))
    rate, oracle = cols["success_rate"][first], cols["oracle_success_rate"][first]
    count = rate * n
    if not (math.isfinite(oracle) and oracle > 0) or abs(count - round(count)) > 1e-6:
        return None
    return normalized_interval(round(count), n, float(oracle))


def final_success(run: RunDir, success: np.ndarray) -> tuple[float, str]:
    """(success, source): final_eval.json's success_rate ('final_eval') when training has
    finished, else the last periodic evaluation ('last_periodic')."""
    row = run.read_final_eval()
    if row is None:
        return float(success[-1]), "last_periodic"
    return float(row["success_rate"]), "final_eval"


def training_shares(run: RunDir) -> dict:
    """Trained episodes, how many of them went over the failure budget, and the per-episode
    means of violation and teacher_share (None when no episode has been logged)."""
    if not run.episodes_csv.is_file():
        return {
            "episodes": 0,
            "violation_episodes": 0,
            "violation_share": None,
            "teacher_share": None,
        }
    cols = _read_csv(run.episodes_csv, ["violation", "teacher_share"])
    n = len(cols["violation"])
    return {
        "episodes": n,
        "violation_episodes": int(np.count_nonzero(cols["violation"])),
        "violation_share": float(cols["violation"].mean()) if n else None,
        "teacher_share": float(cols["teacher_share"].mean()) if n else None,
    }


# -- the metrics over curves -----------------------------------------------------------------
def time_to_threshold(episodes: np.ndarray, success: np.ndarray, level: float) -> int | None:
    """First evaluated episode with success >= level (None if never)."""
    hits = np.flatnonzero(np.asarray(success) >= level - TOLERANCE)
    return int(episodes[hits[0]]) if hits.size else None


def first_interval(episodes: np.ndarray) -> int:
    """Episodes between the first two evaluations (1 with a single evaluation): the time
    counted for a level already reached at the first evaluation."""
    return int(episodes[1] - episodes[0]) if len(episodes) > 1 and episodes[1] > episodes[0] else 1


def time_to_threshold_ratio(
    tl_time: int | None, scratch_time: int | None, tl_interval: int, scratch_interval: int
) -> float | None:
    """scratch time / TL time; a time of 0 counts as the run's first evaluation interval."""
    if tl_time is None or scratch_time is None:
        return None
    return (scratch_time or scratch_interval) / (tl_time or tl_interval)


def ratio_bound(tl_time: int | None, scratch_time: int | None) -> str | None:
    """What ``time_to_threshold_ratio`` is when a run was at the level at its first evaluation
    (its time 0 counted as one interval): ">=" (a lower bound) when only TL was, "<=" when only
    scratch was; None when the ratio is a plain one (or there is none)."""
    if tl_time is None or scratch_time is None or (tl_time == 0) == (scratch_time == 0):
        return None
    return ">=" if tl_time == 0 else "<="


def area_under_curve(episodes: np.ndarray, success: np.ndarray) -> float:
    """Trapezoid area over the evaluated episodes / their span: the mean success in training."""
    x = np.asarray(episodes, dtype=float)
    y = np.asarray(success, dtype=float)
    span = x[-1] - x[0]
    if span <= 0:
        return float(y.mean())
    return float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2.0) / span)


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None


# -- comparability -------------------------------------------------------------------------
def _get(cfg: dict, section: str, key: str):
    part = cfg.get(section)
    return part.get(key) if isinstance(part, dict) else None


def comparability_warnings(tl: RunDir, tl_cfg: dict, scratch: RunDir, scratch_cfg: dict) -> list:
    """Raise BadInputError for a different env or band; return warnings for the rest."""
    for key in ("env", "band"):
        a, b = tl_cfg.get(key), scratch_cfg.get(key)
        if a is None or b is None:
            run = tl if a is None else scratch
            raise BadInputError(f"{run.config}: no '{key}' (not a uavtl run config)")
        if a != b:
            raise BadInputError(
                f"runs not comparable: '{tl.name}' has {key} {a}, '{scratch.name}' has {key} {b}"
            )
    warnings = []
    diffs = [
        f"{s}.{k} {_get(tl_cfg, s, k)!r} vs {_get(scratch_cfg, s, k)!r}"
        for s, k in _EVAL_KEYS
        if _get(tl_cfg, s, k) != _get(scratch_cfg, s, k)
    ]
    if diffs:
        warnings.append(f"different evaluation settings ({'; '.join(diffs)})")
    skip = {"name", "description", "evaluation", "mission"}
    tl_sc, sc_sc = tl_cfg.get("scenario") or {}, scratch_cfg.get("scenario") or {}
    city = sorted(
        k for k in set(tl_sc) | set(sc_sc) if k not in skip and tl_sc.get(k) != sc_sc.get(k)
    )
    if city:
        warnings.append(f"different city settings (scenario {', '.join(city)})")
    if _get(tl_cfg, "training", "episodes") != _get(scratch_cfg, "training", "episodes"):
        warnings.append(
            f"different training lengths ({_get(tl_cfg, 'training', 'episodes')} vs "
            f"{_get(scratch_cfg, 'training', 'episodes')} episodes)"
        )
    if not isinstance(tl_cfg.get("transfer"), dict):
        warnings.append(f"'{tl.name}' is not a transfer run (no transfer section in its config)")
    if isinstance(scratch_cfg.get("transfer"), dict):
        warnings.append(f"'{scratch.name}' is a transfer run, not a scratch baseline")
    return warnings


# -- the comparison ------------------------------------------------------------------------
def compare_runs(tl: RunDir, scratch: RunDir, threshold: float = 0.9) -> dict:
    """One row with the transfer metrics of ``tl`` against ``scratch`` (module docstring)."""
    if not (isinstance(threshold, int | float) and 0 < threshold <= 1):
        raise BadInputError(f"threshold must be in (0, 1], got {threshold!r}")
    if tl.root.resolve() == scratch.root.resolve():
        raise BadInputError(f"TL and scratch run are the same run '{tl.name}'")
    tl_cfg, sc_cfg = tl.read_config(), scratch.read_config()  # checked: a mapping, sections
    warnings = comparability_warnings(tl, tl_cfg, scratch, sc_cfg)

    tl_ep, tl_ok, tl_norm = read_eval_curve(tl)
    sc_ep, sc_ok, sc_norm = read_eval_curve(scratch)
    tl_final, tl_src = final_success(tl, tl_ok)
    sc_final, sc_src = final_success(scratch, sc_ok)
    for run, ep, src in ((tl, tl_ep, tl_src), (scratch, sc_ep, sc_src)):
        if ep[0] != 0:
            warnings.append(f"'{run.name}' is first evaluated at episode {ep[0]}, not 0")
        if src != "final_eval":
            warnings.append(
                f"'{run.name}' has no final_eval.json (unfinished): its final success is the "
                f"periodic evaluation at episode {ep[-1]}"
            )
    if tl_ep[-1] != sc_ep[-1]:
        warnings.append(
            f"the curves end at different episodes ({tl_ep[-1]} vs {sc_ep[-1]}): their areas "
            "average different spans"
        )
    level = threshold * sc_final
    if sc_final == 0:
        warnings.append("scratch final success is 0: every run reaches the threshold at once")
    tl_t = time_to_threshold(tl_ep, tl_ok, level)
    sc_t = time_to_threshold(sc_ep, sc_ok, level)
    tl_area, sc_area = area_under_curve(tl_ep, tl_ok), area_under_curve(sc_ep, sc_ok)
    tl_shares, scratch_shares = training_shares(tl), training_shares(scratch)
    for run, shares in ((tl, tl_shares), (scratch, scratch_shares)):
        if shares["episodes"] == 0:
            warnings.append(
                f"'{run.name}' has no training episodes logged ({run.episodes_csv} missing or "
                "empty): its over-budget share and the safety test are not available"
            )
    tl_n0, sc_n0 = finite_or_none(tl_norm[0]), finite_or_none(sc_norm[0])
    tl_ci, sc_ci = start_interval(tl, tl_cfg), start_interval(scratch, sc_cfg)
    safety = over_budget_test(
        tl_shares["violation_episodes"],
        tl_shares["episodes"],
        scratch_shares["violation_episodes"],
        scratch_shares["episodes"],
    )
    transfer = tl_cfg.get("transfer")
    return {
        "tl_run": tl.name,
        "scratch_run": scratch.name,
        "env": tl_cfg["env"],
        "band": tl_cfg["band"],
        "teacher": transfer.get("teacher") if isinstance(transfer, dict) else None,
        "threshold": float(threshold),
        "threshold_success": level,
        "tl_start_success": float(tl_ok[0]),
        "tl_start_normalized": tl_n0,
        "scratch_start_success": float(sc_ok[0]),
        "scratch_start_normalized": sc_n0,
        # 95 % Wilson interval of the normalised success at episode 0 (start_interval)
        "tl_start_normalized_low": None if tl_ci is None else tl_ci[0],
        "tl_start_normalized_high": None if tl_ci is None else tl_ci[1],
        "scratch_start_normalized_low": None if sc_ci is None else sc_ci[0],
        "scratch_start_normalized_high": None if sc_ci is None else sc_ci[1],
        "jumpstart": float(tl_ok[0] - sc_ok[0]),
        "jumpstart_normalized": None if tl_n0 is None or sc_n0 is None else tl_n0 - sc_n0,
        "tl_final_success": tl_final,
        "tl_final_source": tl_src,
        "scratch_final_success": sc_final,
        "scratch_final_source": sc_src,
        "asymptotic_gain": tl_final - sc_final,
        "tl_time_to_threshold": tl_t,
        "scratch_time_to_threshold": sc_t,
        "time_to_threshold_ratio": time_to_threshold_ratio(
            tl_t, sc_t, first_interval(tl_ep), first_interval(sc_ep)
        ),
        "time_to_threshold_ratio_bound": ratio_bound(tl_t, sc_t),
        "tl_area": tl_area,
        "scratch_area": sc_area,
        "transfer_ratio": _ratio(tl_area, sc_area),
        "tl_violation_share": tl_shares["violation_share"],
        "scratch_violation_share": scratch_shares["violation_share"],
        "tl_violation_episodes": tl_shares["violation_episodes"],
        "scratch_violation_episodes": scratch_shares["violation_episodes"],
        # Fisher's exact test of the two counts (budget_test.py): is TL's rate lower?
        "violation_p_lower": None if safety is None else safety["p_lower"],
        "violation_p_two_sided": None if safety is None else safety["p_two_sided"],
        "tl_teacher_share": tl_shares["teacher_share"],
        "tl_episodes": tl_shares["episodes"],
        "scratch_episodes": scratch_shares["episodes"],
        "warnings": warnings,
    }
