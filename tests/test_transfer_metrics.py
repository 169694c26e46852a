"""Transfer metrics (docs/model.md, section 10) on hand-made run folders, and
``uavtl compare`` end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.cli_helpers import run_uavtl
from tests.test_budget_test import brute_force
from tests.test_evaluation import wilson_by_hand
from uavtl_cli.cli.eval_commands import results_folder_name
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.training.loop import EPISODE_COLUMNS, EVAL_COLUMNS
from uavtl_cli.training.runs import RunDir
from uavtl_cli.transfer.metrics import (
    area_under_curve,
    compare_runs,
    ratio_bound,
    read_eval_curve,
    start_interval,
    time_to_threshold,
)
from uavtl_cli.transfer.metrics_tables import compare_lines

SCENARIO = {"name": "highrise", "seed": 0, "evaluation": {"episodes": 500, "seed": 7}}
TRAINING = {"algo": "robust", "episodes": 300, "eval_every": 100, "eval_starts": 100}
TRANSFER = {"teacher": "teach", "teacher_algo": "robust", "noise_std": 0.1, "theta_m": 20.0}


def make_run(
    workdir: Path,
    name: str,
    episodes: list[int],
    success: list[float],
    oracle: float = 0.8,
    final: float | None = None,
    violation: list[int] = (),
    teacher: list[float] = (),
    env: str = "highrise",
    band: str = "mmwave",
    transfer: dict | None = None,
    training: dict | None = None,
) -> RunDir:
    """A run folder with only the files the metrics read: config (resolved, as a real run's,
    since reading it checks its values), the two logs, final_eval.json."""
    run = RunDir(workdir / "runs" / name)
    (run.root / "metrics").mkdir(parents=True)
    config = {
        "env": env,
        "band": band,
        "scenario": resolve(SCENARIO, "test"),
        "training": resolve_training({**TRAINING, **(training or {})}),
    }
    if transfer is not None:
        config["transfer"] = transfer
    run.config.write_text(yaml.safe_dump(config))
    lines = [",".join(EVAL_COLUMNS)]
    for ep, s in zip(episodes, success, strict=True):
        values = [
            ep,
            s,
            s / oracle if oracle else float("nan"),
            oracle,
            30.0,
            2.0,
            0.1,
            0.05,
            ep * 0.1,
        ]
        lines.append(",".join(map(str, values)))
    run.evals_csv.write_text("\n".join(lines) + "\n")
    lines = [",".join(EPISODE_COLUMNS)]
    for i, (v, t) in enumerate(zip(violation, teacher or [0.0] * len(violation), strict=True)):
        lines.append(",".join(map(str, [i, 40, -20.0, 20.0, 3, 1, v, t, 0.0, i * 0.1])))
    run.episodes_csv.write_text("\n".join(lines) + "\n")
    if final is not None:
        run.final_eval.write_text(json.dumps({"rows": [{"success_rate": final, "run": name}]}))
    return run


@pytest.fixture
def pair(tmp_path):
    """TL reaches 0.9 x 0.8 = 0.72 at episode 200, scratch exactly 0.72 at episode 300."""
    tl = make_run(
        tmp_path,
        "tl",
        [0, 100, 200, 300],
        [0.4, 0.6, 0.8, 0.9],
        final=0.85,
        violation=[1, 0, 0, 1],
        teacher=[0.5, 0.3, 0.1, 0.1],
        transfer=TRANSFER,
    )
    scratch = make_run(
        tmp_path,
        "scratch",
        [0, 100, 200, 300],
        [0.1, 0.2, 0.5, 0.72],
        final=0.8,
        violation=[1, 1, 1, 0],
    )
    return tl, scratch


def test_every_metric_by_hand(pair):
    row = compare_runs(*pair)
    assert (row["tl_run"], row["scratch_run"], row["env"], row["band"]) == (
        "tl",
        "scratch",
        "highrise",
        "mmwave",
    )
    assert row["teacher"] == "teach" and row["threshold"] == 0.9
    assert row["threshold_success"] == pytest.approx(0.72)
    # jumpstart: episode 0; normalised = success / oracle 0.8
    assert row["tl_start_success"] == pytest.approx(0.4)
    assert row["tl_start_normalized"] == pytest.approx(0.5)
    assert row["scratch_start_normalized"] == pytest.approx(0.125)
    assert row["jumpstart"] == pytest.approx(0.3)
    assert row["jumpstart_normalized"] == pytest.approx(0.375)
    # asymptotic: from final_eval.json, not the last periodic evaluation (0.9, 0.72)
    assert (row["tl_final_success"], row["tl_final_source"]) == (0.85, "final_eval")
    assert (row["scratch_final_success"], row["scratch_final_source"]) == (0.8, "final_eval")
    assert row["asymptotic_gain"] == pytest.approx(0.05)
    # time to threshold: 0.72 >= 0.9 * 0.8 = 0.7200000000000001 counts (rounding tolerance)
    assert row["tl_time_to_threshold"] == 200
    assert row["scratch_time_to_threshold"] == 300
    assert row["time_to_threshold_ratio"] == pytest.approx(1.5)
    assert row["time_to_threshold_ratio_bound"] is None
    # areas: TL (50 + 70 + 85) / 300, scratch (15 + 35 + 61) / 300
    assert row["tl_area"] == pytest.approx(205 / 300)
    assert row["scratch_area"] == pytest.approx(111 / 300)
    assert row["transfer_ratio"] == pytest.approx(205 / 111)
    assert row["tl_violation_share"] == pytest.approx(0.5)
    assert row["scratch_violation_share"] == pytest.approx(0.75)
    assert row["tl_teacher_share"] == pytest.approx(0.25)
    assert (row["tl_episodes"], row["scratch_episodes"]) == (4, 4)
    # 2 of 4 against 3 of 4 over the budget, Fisher's exact test by brute force
    assert (row["tl_violation_episodes"], row["scratch_violation_episodes"]) == (2, 3)
    lower, two = brute_force(2, 4, 3, 4)
    assert row["violation_p_lower"] == pytest.approx(lower)  # 0.5
    assert row["violation_p_two_sided"] == pytest.approx(two)  # 1.0
    cells = {c[0]: c[1:] for c in compare_lines(row)}
    counts = cells["training episodes over the budget (count; Fisher's exact test)"]
    assert counts == ("2 of 4", "3 of 4", "p (TL lower) 0.5, two-sided 1")
    assert row["warnings"] == []
    json.dumps(row, allow_nan=False)  # plain JSON: no inf, no NaN


def test_start_interval_is_wilson_over_the_oracle(pair):
    row = compare_runs(*pair)
    # TL: 40 of the 100 evaluation starts, oracle 0.8; scratch: 10 of 100
    for who, k in (("tl", 40), ("scratch", 10)):
        low, high = wilson_by_hand(k, 100)
        assert row[f"{who}_start_normalized_low"] == pytest.approx(low / 0.8, abs=1e-12)
        assert row[f"{who}_start_normalized_high"] == pytest.approx(high / 0.8, abs=1e-12)
        assert row[f"{who}_start_normalized_low"] < row[f"{who}_start_normalized"]
        assert row[f"{who}_start_normalized"] < row[f"{who}_start_normalized_high"]
    cells = {c[0]: c[1:] for c in compare_lines(row)}
    tl_cell = cells["normalised success at episode 0, 95 % Wilson interval"][0]
    low, high = wilson_by_hand(40, 100)
    assert tl_cell == f"[{low / 0.8:.3f}, {high / 0.8:.3f}]"


def test_start_interval_counts_the_starts_flown(tmp_path):
    # eval_starts above the evaluation pool: the loop flies the pool's 500 (loop.py's slice)
    run = make_run(tmp_path, "a", [0, 100], [0.4, 0.5], training={"eval_starts": 600})
    low, high = wilson_by_hand(200, 500)
    interval = start_interval(run, run.read_config())
    assert interval == pytest.approx((low / 0.8, high / 0.8), abs=1e-12)
    # a rate that is no whole count of the starts, or no start count: no interval
    run = make_run(tmp_path, "b", [0, 100], [0.405, 0.5])
    assert start_interval(run, run.read_config()) is None
    run = make_run(tmp_path, "c", [0, 100], [0.4, 0.5])
    assert start_interval(run, {"training": {}, "scenario": {}}) is None  # no start count
    # every start the oracle solves flown successfully: the upper end stops at 1
    run = make_run(tmp_path, "e", [0, 100], [0.8, 0.8], oracle=0.8)
    low, high = wilson_by_hand(80, 100)
    assert high / 0.8 > 1
    assert start_interval(run, run.read_config()) == pytest.approx((low / 0.8, 1.0), abs=1e-12)
    # an oracle that solved none of the starts: no normalised interval
    run = make_run(tmp_path, "d", [0, 100], [0.0, 0.0], oracle=0.0)
    assert start_interval(run, run.read_config()) is None


def test_read_eval_curve_sorts_by_episode(tmp_path):
    run = make_run(tmp_path, "r", [100, 0, 200], [0.5, 0.2, 0.4], oracle=0.5)
    episodes, success, normalized = read_eval_curve(run)
    assert episodes.tolist() == [0, 100, 200] and episodes.dtype == np.int64
    assert success.tolist() == [0.2, 0.5, 0.4]
    assert normalized == pytest.approx([0.4, 1.0, 0.8])


def test_tl_never_reaches_threshold_and_unfinished_scratch(tmp_path):
    tl = make_run(tmp_path, "tl", [0, 100, 200], [0.1, 0.2, 0.3], final=0.3, transfer=TRANSFER)
    scratch = make_run(tmp_path, "sc", [0, 100, 200], [0.1, 0.5, 0.8])  # no final_eval.json
    row = compare_runs(tl, scratch, threshold=0.5)
    assert (row["scratch_final_success"], row["scratch_final_source"]) == (0.8, "last_periodic")
    assert row["threshold_success"] == pytest.approx(0.4)
    assert row["tl_time_to_threshold"] is None
    assert row["scratch_time_to_threshold"] == 100
    assert row["time_to_threshold_ratio"] is None
    assert row["asymptotic_gain"] == pytest.approx(-0.5)
    assert any("'sc' has no final_eval.json" in w for w in row["warnings"])
    assert row["tl_violation_share"] is None and row["tl_episodes"] == 0  # no episode logged
    assert row["violation_p_lower"] is None and row["violation_p_two_sided"] is None
    cells = dict((c[0][:8], c[1:]) for c in compare_lines(row))
    assert cells["episodes"] == ("never", "100", "-")


def test_tl_reaches_threshold_at_episode_zero(tmp_path):
    """Episode 0 counts as the first evaluation interval (50), so the ratio is 100 / 50 >= 2."""
    tl = make_run(tmp_path, "tl", [0, 50, 100], [0.9, 0.9, 0.95], final=0.95, transfer=TRANSFER)
    scratch = make_run(tmp_path, "sc", [0, 50, 100], [0.1, 0.5, 0.8], final=0.8)
    row = compare_runs(tl, scratch)
    assert row["tl_time_to_threshold"] == 0 and row["scratch_time_to_threshold"] == 100
    assert row["time_to_threshold_ratio"] == pytest.approx(2.0)
    assert row["time_to_threshold_ratio_bound"] == ">="  # a lower bound, in the JSON too
    ttt = next(c for c in compare_lines(row) if c[0].startswith("episodes to"))
    assert ttt[3] == "ratio >= 2.00"
    assert ttt[0].startswith("episodes to success >= 0.720")


def test_both_reach_at_episode_zero_gives_ratio_one(tmp_path):
    tl = make_run(tmp_path, "tl", [0, 100], [0.5, 0.6], final=0.6, transfer=TRANSFER)
    scratch = make_run(tmp_path, "sc", [0, 100], [0.5, 0.5], final=0.5)
    row = compare_runs(tl, scratch)
    assert row["tl_time_to_threshold"] == row["scratch_time_to_threshold"] == 0
    assert row["time_to_threshold_ratio"] == pytest.approx(1.0)
    assert row["time_to_threshold_ratio_bound"] is None  # both at once: the intervals' ratio


def test_ratio_bound_says_which_side_started_at_the_level():
    assert ratio_bound(0, 100) == ">="  # only TL at the level before training
    assert ratio_bound(100, 0) == "<="  # only scratch
    assert ratio_bound(0, 0) is None and ratio_bound(100, 300) is None
    assert ratio_bound(None, 0) is None and ratio_bound(0, None) is None  # no ratio at all


def test_curve_helpers():
    assert area_under_curve(np.array([0]), np.array([0.3])) == pytest.approx(0.3)
    # uneven spacing: (50 * 0.5 + 150 * 1.5) / 200
    assert area_under_curve(np.array([0, 50, 200]), np.array([0.0, 1.0, 2.0])) == pytest.approx(
        (25 + 225) / 200
    )
    eps = np.array([0, 10, 20])
    assert time_to_threshold(eps, np.array([0.1, 0.5, 0.4]), 0.45) == 10
    assert time_to_threshold(eps, np.array([0.1, 0.2, 0.3]), 0.45) is None


def test_zero_scratch_area_and_zero_final(tmp_path):
    tl = make_run(tmp_path, "tl", [0, 100], [0.2, 0.4], final=0.4, transfer=TRANSFER)
    scratch = make_run(tmp_path, "sc", [0, 100], [0.0, 0.0], final=0.0)
    row = compare_runs(tl, scratch)
    assert row["transfer_ratio"] is None and row["scratch_area"] == 0.0
    assert any("scratch final success is 0" in w for w in row["warnings"])


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"env": "urban"}, "has env highrise, 'sc' has env urban"),
        ({"band": "sub6"}, "has band mmwave, 'sc' has band sub6"),
    ],
)
def test_different_env_or_band_is_an_error(tmp_path, kwargs, fragment):
    tl = make_run(tmp_path, "tl", [0, 100], [0.2, 0.4], transfer=TRANSFER)
    scratch = make_run(tmp_path, "sc", [0, 100], [0.1, 0.3], **kwargs)
    with pytest.raises(BadInputError, match="runs not comparable") as err:
        compare_runs(tl, scratch)
    assert fragment in str(err.value)


def test_other_differences_are_warnings(tmp_path):
    tl = make_run(tmp_path, "tl", [0, 100], [0.2, 0.4], final=0.4)  # no transfer section
    scratch = make_run(
        tmp_path,
        "sc",
        [0, 50, 100, 150],
        [0.1, 0.2, 0.3, 0.3],
        final=0.3,
        transfer=TRANSFER,
        training={"eval_starts": 50, "eval_every": 50, "episodes": 150},
    )
    warnings = compare_runs(tl, scratch)["warnings"]
    text = " | ".join(warnings)
    assert "different evaluation settings" in text
    assert "training.eval_starts 100 vs 50" in text and "training.eval_every 100 vs 50" in text
    assert "different training lengths (300 vs 150 episodes)" in text
    assert "curves end at different episodes (100 vs 150)" in text
    assert "'tl' is not a transfer run" in text and "'sc' is a transfer run" in text


def test_bad_runs(tmp_path):
    tl = make_run(tmp_path, "tl", [0, 100], [0.2, 0.4], transfer=TRANSFER)
    scratch = make_run(tmp_path, "sc", [0, 100], [0.1, 0.3])
    with pytest.raises(BadInputError, match="threshold must be in"):
        compare_runs(tl, scratch, threshold=0.0)
    with pytest.raises(BadInputError, match="same run"):
        compare_runs(tl, tl)
    scratch.final_eval.write_text("{not json")
    with pytest.raises(BadInputError, match="not a final evaluation"):
        compare_runs(tl, scratch)
    scratch.final_eval.unlink()
    scratch.evals_csv.write_text("episode,success_rate\n0,0.1\n")
    with pytest.raises(BadInputError, match="missing column"):
        compare_runs(tl, scratch)
    scratch.evals_csv.write_text(",".join(EVAL_COLUMNS) + "\n")
    with pytest.raises(BadInputError, match="no periodic evaluations yet"):
        compare_runs(tl, scratch)
    scratch.evals_csv.unlink()
    with pytest.raises(BadInputError, match="no periodic evaluations"):
        compare_runs(tl, scratch)


# -- the command ---------------------------------------------------------------------------
@pytest.mark.slow
def test_cli_compare_writes_tables(pair, tmp_path):
    out = tmp_path / "cmp"
    res = run_uavtl(
        "eval", "--compare", "tl", "scratch", "--threshold", "0.9", "--out", str(out),
        workdir=tmp_path, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""  # comparable runs: no warning
    assert "transfer ratio 1.85" in res.stdout and "ratio 1.50" in res.stdout
    assert "wrote compare.json, compare.csv, compare.md, compare.tex" in res.stdout
    names = {"compare.json", "compare.csv", "compare.md", "compare.tex"}
    assert {p.name for p in out.iterdir()} == names
    (row,) = json.loads((out / "compare.json").read_text())["rows"]
    assert row == compare_runs(*pair)
    csv_lines = (out / "compare.csv").read_text().splitlines()
    assert len(csv_lines) == 2 and csv_lines[0].startswith("tl_run,scratch_run,env,band")
    md = (out / "compare.md").read_text()
    assert "| success at episode 0 (jumpstart) | 0.400 | 0.100 | +0.300 |" in md
    assert "| final success (asymptotic) | 0.850 (final_eval) | 0.800 (final_eval) | +0.050 |" in md
    tex = (out / "compare.tex").read_text()
    assert "\\toprule" in tex and "\\bottomrule" in tex and "final\\_eval" in tex
    assert "$\\geq$ 0.720" in tex


@pytest.mark.slow
def test_cli_compare_default_folder_and_warnings(tmp_path):
    make_run(tmp_path, "tl", [0, 100], [0.2, 0.4], final=0.4)
    make_run(tmp_path, "sc", [0, 100], [0.1, 0.3], training={"eval_starts": 50})
    res = run_uavtl("eval", "--compare", "tl", "sc", workdir=tmp_path, timeout=120)
    assert res.returncode == 0, res.stderr
    warnings = res.stderr.strip().splitlines()
    assert warnings and all(line.startswith("warning: ") for line in warnings)
    assert any("different evaluation settings" in line for line in warnings)
    rows = json.loads((tmp_path / "eval" / "tl-sc" / "compare.json").read_text())["rows"]
    assert rows[0]["threshold"] == 0.9 and rows[0]["tl_run"] == "tl"


LONG_TL = "highrise-robust-ctc05-tl-no-weights-e1000-s0"
LONG_SCRATCH = [f"highrise-robust-ctc05-mmwave-scratch-e1000-s{s}" for s in "01"]


def test_results_folder_name_keeps_long_joins_apart():
    assert results_folder_name(("tl", "sc")) == "tl-sc"
    a, b = (results_folder_name((LONG_TL, name)) for name in LONG_SCRATCH)
    joins = ["-".join((LONG_TL, name)) for name in LONG_SCRATCH]
    assert joins[0][:80] == joins[1][:80] and joins[0] != joins[1]  # the old cut collided
    assert len(a) == len(b) == 80 and a != b and a.startswith(LONG_TL)
    assert a == results_folder_name((LONG_TL, LONG_SCRATCH[0]))  # deterministic


@pytest.mark.slow
def test_cli_compare_long_names_write_separate_folders(tmp_path):
    """Comparing one learner with two scratch seeds keeps both tables (names past 80 chars)."""
    tl, scratch = LONG_TL, LONG_SCRATCH
    make_run(tmp_path, tl, [0, 100], [0.2, 0.4], final=0.4, transfer=TRANSFER)
    for name, final in zip(scratch, (0.3, 0.35), strict=True):
        make_run(tmp_path, name, [0, 100], [0.1, 0.3], final=final)
    for name in scratch:
        res = run_uavtl("eval", "--compare", tl, name, workdir=tmp_path, timeout=120)
        assert res.returncode == 0, res.stderr
    folders = sorted((tmp_path / "eval").iterdir())
    assert len(folders) == 2
    rows = [json.loads((f / "compare.json").read_text())["rows"][0] for f in folders]
    assert sorted(r["scratch_run"] for r in rows) == scratch


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--compare", "tl", "nope"], "no run 'nope' in"),
        (["--compare", "tl", "sc", "--run", "tl"], "--compare cannot be combined with --run"),
        (["--compare", "tl", "sc", "--policy", "oracle"], "cannot be combined with --policy"),
        (["--compare", "tl", "sc", "--episodes", "5"], "cannot be combined with --episodes"),
        (["--threshold", "0.5"], "--threshold needs --compare"),
        (["--compare", "tl", "sc", "--threshold", "0"], "--threshold"),
        (["--compare", "tl", "other"], "runs not comparable"),
    ],
)
def test_cli_compare_bad_input(tmp_path, args, fragment):
    make_run(tmp_path, "tl", [0, 100], [0.2, 0.4], transfer=TRANSFER)
    make_run(tmp_path, "sc", [0, 100], [0.1, 0.3])
    make_run(tmp_path, "other", [0, 100], [0.1, 0.3], band="sub6")
    res = run_uavtl("eval", *args, workdir=tmp_path, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0]
    assert "Traceback" not in res.stderr
    if "nope" in args:
        assert "(runs: other, sc, tl)" in lines[0]
    assert not (tmp_path / "eval").exists()
