"""``uavtl report``: figures and tables from run folders, numbers checked against the fixtures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.cli_helpers import run_uavtl
from tests.figure_checks import assert_figure
from tests.report_fixtures import make_fixture_workdir, matching, sd
from uavtl_cli.errors import BadInputError
from uavtl_cli.evaluation.budget_test import over_budget_test
from uavtl_cli.report.build import default_out, write_report
from uavtl_cli.report.claims import claim_rows, time_point_met
from uavtl_cli.report.collect import collect_runs
from uavtl_cli.report.figures import FIGURES
from uavtl_cli.report.formats import cell, latex
from uavtl_cli.report.tables import TABLES, transfer_columns, transfer_rows
from uavtl_cli.training.runs import RunDir
from uavtl_cli.transfer.metrics import compare_runs

FIXTURE_FIGURES = [n for n in FIGURES if n != "fig6_radio_maps_highrise"]
SUFFIXES = (".md", ".csv", ".tex", ".json")


@pytest.fixture(scope="module")
def fixture(tmp_path_factory):
    work = tmp_path_factory.mktemp("reportwork")
    runs = make_fixture_workdir(work)
    result = write_report([work], work / "report", quiet=True)
    return work, runs, result


def rows_of(work: Path, stem: str) -> list[dict]:
    return json.loads((work / "report" / "tables" / f"{stem}.json").read_text())["rows"]


@pytest.mark.slow
def test_every_figure_and_table_is_written(fixture):
    work, runs, result = fixture
    out = work / "report"
    for name in FIXTURE_FIGURES:
        assert result["figures"][name] == out / "figures" / f"{name}.png"
        assert_figure(out / "figures" / f"{name}.png")
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        f"{n}.png" for n in FIXTURE_FIGURES
    )
    for stem in TABLES:
        assert [p.suffix for p in result["tables"][stem]] == [".json", ".csv", ".md", ".tex"]
        for suffix in SUFFIXES:
            assert (out / "tables" / f"{stem}{suffix}").stat().st_size > 100
        tex = (out / "tables" / f"{stem}.tex").read_text()
        assert "\\toprule" in tex and "\\bottomrule" in tex and "±" not in tex
    assert sorted(result["runs"]) == sorted(r.name for r in runs)


def test_figure_6_is_skipped_without_checkpoints(fixture):
    work, _, result = fixture
    assert "checkpoint" in result["skipped"]["fig6_radio_maps_highrise"]
    index = (work / "report" / "index.md").read_text()
    line = next(li for li in index.splitlines() if "fig6_radio_maps_highrise" in li)
    assert "skipped" in line and "checkpoint" in line
    for name in FIXTURE_FIGURES:
        assert f"(figures/{name}.png)" in index
    for stem in TABLES:
        assert f"tables/{stem}.md" in index
    assert "highrise-robust-s2" in index and "unfinished" in index  # the note


def test_final_success_table_matches_fixture_numbers(fixture):
    work, runs, _ = fixture
    rows = rows_of(work, "final_success")
    finished = [r for r in runs if r.finished and r.ablation in ("-", "full")]
    keys = {(r.env, r.band, r.kind, r.algo, r.d_th) for r in finished}
    assert len(rows) == len(keys) == 2 * 2 * 3 + 2  # envs x algos x kinds, plus the d_th sweep
    for row in rows:
        group = matching(
            finished,
            env=row["env"],
            band=row["band"],
            kind=row["kind"],
            algo=row["algo"],
            d_th=row["d_th"],
        )
        assert row["n_seeds"] == len(group) and row["seeds"] == sorted(r.seed for r in group)
        for key in ("success_rate", "normalized_success", "violation_rate", "mean_steps"):
            values = [r.final[key] for r in group]
            assert row[f"{key}_mean"] == pytest.approx(np.mean(values), abs=1e-12)
            assert row[f"{key}_sd"] == pytest.approx(sd(values), abs=1e-12)
        train = [r.episodes["violation"].mean() for r in group]
        assert row["train_violation_mean"] == pytest.approx(np.mean(train), abs=1e-12)
        assert row["train_violation_sd"] == pytest.approx(sd(train), abs=1e-12)
    # the unfinished seed 2 is left out; the markdown shows mean ± SD
    hr = next(
        r
        for r in rows
        if (r["env"], r["kind"], r["algo"], r["d_th"]) == ("highrise", "teacher", "robust", 10)
    )
    assert hr["seeds"] == [0, 1]
    md = (work / "report" / "tables" / "final_success.md").read_text()
    assert f"{hr['success_rate_mean']:.3f} ± {hr['success_rate_sd']:.3f}" in md


def test_transfer_tables_pair_runs_and_match_compare_runs(fixture):
    work, runs, _ = fixture
    pairs = rows_of(work, "transfer_pairs")
    transfers = matching(runs, kind="transfer")
    assert sorted(p["run"] for p in pairs) == sorted(r.name for r in transfers)
    for p in pairs:
        t = next(r for r in transfers if r.name == p["run"])
        assert p["scratch_run"] == f"{t.env}-{t.algo}-mm-s{t.seed}"  # same env, algo, seed
        expected = compare_runs(
            RunDir(work / "runs" / t.name), RunDir(work / "runs" / p["scratch_run"]), 0.9
        )
        for key in ("jumpstart", "transfer_ratio", "tl_area", "asymptotic_gain"):
            assert p[key] == pytest.approx(expected[key], abs=1e-12), key
    summary = rows_of(work, "transfer_metrics")
    row = next(
        r for r in summary if (r["env"], r["algo"], r["ablation"]) == ("urban", "dueling", "full")
    )
    mine = [
        p for p in pairs if (p["env"], p["algo"], p["ablation"]) == ("urban", "dueling", "full")
    ]
    assert row["n_seeds"] == len(mine) == 2
    ratios = [p["transfer_ratio"] for p in mine]
    assert row["transfer_ratio_mean"] == pytest.approx(np.mean(ratios), abs=1e-12)
    assert row["transfer_ratio_sd"] == pytest.approx(sd(ratios), abs=1e-12)


def test_safety_tests_pool_the_counts_over_seeds(fixture):
    """Per pair, Fisher's p-value of compare_runs; over seeds, the test of the summed counts
    (never a mean of p-values), which the transfer-safety claim quotes."""
    work, _, _ = fixture
    pairs = rows_of(work, "transfer_pairs")
    summary = rows_of(work, "transfer_metrics")
    claims = {(c["claim"], c["env"]): c for c in rows_of(work, "claims")}
    for row in summary:
        assert "violation_p_lower_mean" not in row
        group = [p for p in pairs if p["run"] in row["runs"]]
        for p in group:
            assert p["violation_p_lower"] == pytest.approx(
                over_budget_test(
                    p["tl_violation_episodes"],
                    p["tl_episodes"],
                    p["scratch_violation_episodes"],
                    p["scratch_episodes"],
                )["p_lower"]
            )
        sums = [
            sum(p[k] for p in group)
            for k in ("tl_violation_episodes", "tl_episodes", "scratch_violation_episodes")
        ] + [sum(p["scratch_episodes"] for p in group)]
        assert sums[0] > 0 and sums[2] > 0  # the fixture's runs do break the budget
        assert row["tl_violation_episodes_total"] == sums[0]
        assert row["scratch_episodes_total"] == sums[3]
        pooled = over_budget_test(*sums)
        assert row["pooled_violation_p_lower"] == pytest.approx(pooled["p_lower"])
        assert row["pooled_violation_p_two_sided"] == pytest.approx(pooled["p_two_sided"])
        if row["ablation"] == "full":
            evidence = claims[("transfer_safety", f"{row['env']} ({row['teacher_algo']} teacher)")]
            text = f"pooled {sums[0]} / {sums[1]} vs {sums[2]} / {sums[3]} episodes"
            assert text in evidence["evidence"]
            assert f"p (TL lower) {pooled['p_lower']:.3g}" in evidence["evidence"]
    final = rows_of(work, "final_success")
    teachers = {
        (r["env"], r["algo"]): r for r in final if r["kind"] == "teacher" and r["d_th"] == 10
    }
    checked = 0
    for (env, algo), rob in teachers.items():
        if algo != "robust" or (env, "dueling") not in teachers:
            continue
        checked += 1
        due = teachers[(env, "dueling")]
        counts = [
            (r["train_violation_total"], r["train_violation_episodes_total"]) for r in (rob, due)
        ]
        test = over_budget_test(*counts[0], *counts[1])
        evidence = claims[("robust_safety", env)]["evidence"]
        assert (
            f"pooled {counts[0][0]} / {counts[0][1]} vs {counts[1][0]} / {counts[1][1]}" in evidence
        )
        assert f"p (robust lower) {test['p_lower']:.3g}" in evidence
    assert checked >= 2
    shown = (work / "report" / "tables" / "transfer_pairs.md").read_text()
    assert "| p (TL safer) |" in shown and "over budget (TL)" in shown
    assert (
        "p (TL safer, pooled)" in (work / "report" / "tables" / "transfer_metrics.md").read_text()
    )


@pytest.mark.slow
def test_bounded_time_ratios_are_marked(fixture):
    """A ratio whose TL run was at the level before training is a lower bound: the pair's cell
    says ">=", a group whose seeds are all such bounds says it in front, a mixed group says how
    many of its values are bounds, and the claims' evidence carries the same mark."""
    work, _, _ = fixture
    infos, _, _ = collect_runs([work])

    def compare(tl, scratch, threshold):  # the real row, with TL at the level at once on seed 0
        row = compare_runs(tl, scratch, threshold)
        if tl.name.endswith("-s0") and tl.name.startswith("urban-"):
            row.update(tl_time_to_threshold=0, scratch_time_to_threshold=100)
            row.update(time_to_threshold_ratio=2.0, time_to_threshold_ratio_bound=">=")
        else:  # every other pair a plain ratio
            row.update(tl_time_to_threshold=100, scratch_time_to_threshold=300)
            row.update(time_to_threshold_ratio=3.0, time_to_threshold_ratio_bound=None)
        return row

    pairs, summary = transfer_rows(infos, [], compare=compare)
    column = [
        c for c in transfer_columns(pairs, per_seed=True) if c[0] == "time_to_threshold_ratio"
    ]
    for p in pairs:
        text = cell(p, *column[0][::2])
        bounded = p["run"].startswith("urban-") and p["run"].endswith("-s0")
        assert text.startswith(">= ") == bounded, (p["run"], text)
    by = {(r["env"], r["algo"], r["ablation"]): r for r in summary}
    mixed = by[("urban", "dueling", "full")]  # seed 0 bounded, seed 1 not
    assert mixed["time_to_threshold_ratio_bounds"] == 1
    assert mixed["time_to_threshold_ratio_bound"] == ">="
    assert cell(mixed, "time_to_threshold_ratio*", "{:.2f}").endswith("(1 of 2 bounds)")
    plain = by[("highrise", "dueling", "full")]
    assert plain["time_to_threshold_ratio_bounds"] == 0
    assert "bound" not in cell(plain, "time_to_threshold_ratio*", "{:.2f}")
    assert not cell(plain, "time_to_threshold_ratio*", "{:.2f}").startswith(">=")
    # every seed bounded (one seed's group): the mark in front, in the tables and the claims
    only = [p for p in pairs if p["run"] == "urban-dueling-tl-s0"]
    _, single = transfer_rows(
        [i for i in infos if i.name in ("urban-dueling-tl-s0", "urban-dueling-mm-s0")],
        [],
        compare=compare,
    )
    assert len(only) == 1 and single[0]["time_to_threshold_ratio_bounds"] == 1
    assert cell(single[0], "time_to_threshold_ratio*", "{:.2f}") == ">= 2.00"
    tex = latex(single, transfer_columns(single, per_seed=False), "caption")
    assert r"$\geq$ 2.00" in tex and ">=" not in tex  # LaTeX's text mode has no >
    speed = [
        r for r in claim_rows([], single, lambda env: 10, only) if r["claim"] == "transfer_speed"
    ]
    assert "time ratio >= 2.00" in speed[0]["evidence"]


def test_ablation_table_compares_with_full_runs_of_the_same_seed(fixture):
    work, runs, _ = fixture
    (row,) = rows_of(work, "ablations")
    assert (row["env"], row["algo"], row["ablation"], row["n_seeds"]) == (
        "highrise",
        "robust",
        "no weights",
        2,
    )
    abl = {r.seed: r for r in runs if r.ablation == "no weights"}
    full = {
        r.seed: r
        for r in matching(runs, kind="transfer", env="highrise", algo="robust")
        if r.ablation == "full"
    }
    assert row["full_runs"] == [full[s].name for s in sorted(abl)]
    diffs = [abl[s].final["success_rate"] - full[s].final["success_rate"] for s in sorted(abl)]
    assert row["delta_success_rate_mean"] == pytest.approx(np.mean(diffs), abs=1e-12)
    assert row["delta_success_rate_sd"] == pytest.approx(sd(diffs), abs=1e-12)
    assert row["full_success_rate_mean"] == pytest.approx(
        np.mean([full[s].final["success_rate"] for s in abl]), abs=1e-12
    )
    for key, by_seed in (("train_violation", abl), ("full_train_violation", full)):
        shares = [np.mean(by_seed[s].episodes["violation"]) for s in sorted(abl)]
        assert row[f"{key}_mean"] == pytest.approx(np.mean(shares), abs=1e-12)


def test_claims_follow_the_tables_they_cite(fixture):
    work, _, _ = fixture
    claims = rows_of(work, "claims")
    final = {
        (r["env"], r["algo"]): r
        for r in rows_of(work, "final_success")
        if r["kind"] == "teacher" and r["d_th"] == 10
    }
    metrics = {
        (r["env"], r["teacher_algo"]): r
        for r in rows_of(work, "transfer_metrics")
        if r["ablation"] == "full"
    }
    pairs = rows_of(work, "transfer_pairs")
    envs = sorted({e for e, _ in final})
    by = {(c["claim"], c["env"]): c for c in claims}
    for env in envs:
        rob, due = final[(env, "robust")], final[(env, "dueling")]
        beats = rob["success_rate_mean"] > due["success_rate_mean"]
        assert by[("robust_success", env)]["holds"] == ("yes" if beats else "no")
        safer = rob["train_violation_mean"] < due["train_violation_mean"]
        assert by[("robust_safety", env)]["holds"] == ("yes" if safer else "no")
        assert f"{rob['success_rate_mean']:.3f}" in by[("robust_success", env)]["evidence"]
        for teacher in ("robust", "dueling"):
            m = metrics[(env, teacher)]
            seeds = [p for p in pairs if (p["env"], p["teacher_algo"]) == (env, teacher)]
            seeds = [p for p in seeds if p["ablation"] == "full"]
            assert len(seeds) == m["n_seeds"]

            def met(p):  # transfer bar, a TL run at the level before training meeting it
                tl, sc = p["tl_time_to_threshold"], p["scratch_time_to_threshold"]
                if tl is None or sc is None:
                    return False
                return sc > 0 and (tl == 0 or p["time_to_threshold_ratio"] >= 5)

            fast = all(met(p) for p in seeds) and m["asymptotic_gain_mean"] >= -0.02
            row = by[("transfer_speed", f"{env} ({teacher} teacher)")]
            assert row["holds"] == ("yes" if fast else "no")
            assert f"met in {sum(met(p) for p in seeds)} of {len(seeds)} seeds" in row["evidence"]
        better = (
            metrics[(env, "robust")]["tl_final_success_mean"]
            >= metrics[(env, "dueling")]["tl_final_success_mean"]
        )
        assert by[("robust_teacher", env)]["holds"] == ("yes" if better else "no")
    # grouped by claim, in the order of CLAIMS, and shown in index.md
    order = [c["claim"] for c in claims]
    assert order == sorted(order, key=["robust_success", "robust_safety", "transfer_speed",
                                       "transfer_safety", "robust_teacher"].index)  # fmt: skip
    index = (work / "report" / "index.md").read_text()
    assert "## The paper's claims here" in index and "| robust_success |" in index


def test_transfer_speed_is_judged_pair_by_pair():
    """A TL run at the level before training meets the 1/5 bar whatever its bounded ratio
    says; one seed short of the bar fails the claim even when the mean ratio clears it."""
    ids = {"band": "mmwave", "algo": "robust", "teacher_algo": "robust"}
    ids = {**ids, "ablation": "full", "d_th": 10}

    def pair(env, seed, tl, sc, ratio):
        times = {"tl_time_to_threshold": tl, "scratch_time_to_threshold": sc}
        return {**ids, "env": env, "seed": seed, **times, "time_to_threshold_ratio": ratio}

    assert time_point_met(pair("a", 0, 0, 100, 1.0)) is True  # at the level at episode 0
    assert time_point_met(pair("a", 0, 0, 0, 1.0)) is False  # both at once: no speed-up
    assert time_point_met(pair("a", 0, 100, 0, 0.01)) is False
    assert time_point_met(pair("a", 0, 100, 500, 5.0)) is True
    assert time_point_met(pair("a", 0, 200, 500, 2.5)) is False
    assert time_point_met(pair("a", 0, None, 500, None)) is None
    pairs = [
        pair("urban", 0, 0, 100, 1.0),
        pair("urban", 1, 0, 200, 2.0),
        pair("highrise", 0, 100, 1500, 15.0),
        pair("highrise", 1, 300, 600, 2.0),
    ]
    summary = [
        {
            **ids,
            "env": env,
            "n_seeds": 2,
            "asymptotic_gain_mean": 0.0,
            "asymptotic_gain_sd": 0.0,
            "asymptotic_gain_n": 2,
            "time_to_threshold_ratio_mean": mean,
            "time_to_threshold_ratio_sd": 0.0,
            "time_to_threshold_ratio_n": 2,
        }
        for env, mean in (("urban", 1.5), ("highrise", 8.5))
    ]
    rows = claim_rows([], summary, lambda env: 10, pairs)
    speed = {r["env"]: r for r in rows if r["claim"] == "transfer_speed"}
    urban, highrise = speed["urban (robust teacher)"], speed["highrise (robust teacher)"]
    assert urban["holds"] == "yes"
    assert "met in 2 of 2 seeds (2 at the level before training)" in urban["evidence"]
    assert highrise["holds"] == "no"
    assert "met in 1 of 2 seeds" in highrise["evidence"]


@pytest.mark.slow
def test_subset_skips_what_it_cannot_show_and_cleans_stale_files(fixture, tmp_path):
    work, _, _ = fixture
    out = tmp_path / "rep"
    write_report([work], out, quiet=True)
    teachers = [
        work / "runs" / f"{e}-{a}-s{s}"
        for e in ("highrise", "urban")
        for a in ("robust", "dueling")
        for s in (0, 1)
    ]
    result = write_report(teachers, out, quiet=True)
    assert set(result["figures"]) == {
        "fig1_success_vs_episode",
        "fig2_training_failures",
        "fig3_return_vs_episode",
    }
    assert "two or more values of d_th" in result["skipped"]["fig4_dth_effect"]
    assert "transfer" in result["skipped"]["fig5_transfer_success"]
    assert set(result["tables"]) == {"final_success", "claims"}  # teachers: two claims each
    assert {c["claim"] for c in rows_of_dir(out, "claims")} == {"robust_success", "robust_safety"}
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        f"{n}.png" for n in result["figures"]
    )
    assert not (out / "tables" / "ablations.md").exists()  # stale file of the first report
    assert len(rows_of_dir(out, "final_success")) == 4
    assert default_out([work]) == work / "report"
    assert default_out([work / "runs"]) == work / "report"
    assert default_out(teachers[:1]) == Path("report")


def rows_of_dir(out: Path, stem: str) -> list[dict]:
    return json.loads((out / "tables" / f"{stem}.json").read_text())["rows"]


def test_bad_input_raises_one_line(tmp_path):
    with pytest.raises(BadInputError, match="no such run folder"):
        write_report([tmp_path / "missing"], tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BadInputError, match="neither a run folder"):
        write_report([tmp_path / "empty"], tmp_path / "out")
    (tmp_path / "w" / "runs").mkdir(parents=True)
    with pytest.raises(BadInputError, match="no runs in"):
        write_report([tmp_path / "w"], tmp_path / "out")


@pytest.mark.slow
def test_cli_report_and_bad_input(fixture, tmp_path):
    work, _, _ = fixture
    copy = tmp_path / "w"
    shutil.copytree(work / "runs", copy / "runs")
    res = run_uavtl("report", str(copy), workdir=copy, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "wrote 5 figures and 5 tables" in res.stdout and "skipped fig6" in res.stdout
    for name in FIXTURE_FIGURES:
        assert_figure(copy / "report" / "figures" / f"{name}.png")
    assert (copy / "report" / "index.md").is_file()
    for bad in (tmp_path / "nowhere", tmp_path / "w" / "report"):
        res = run_uavtl("report", str(bad), workdir=copy, timeout=60)
        assert res.returncode == 2
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr


def test_limited_advice_is_its_own_variant_in_reports():
    """A run advised for its first N episodes only is not summed with the full transfer."""
    from uavtl_cli.report.collect import FULL, _ablation_label

    on = {"weights": True, "advice": True, "prefill": True, "advice_episodes": None}
    assert _ablation_label(on) == FULL
    assert _ablation_label({"weights": True}) == FULL  # runs made before the key existed
    assert _ablation_label({**on, "advice_episodes": 200}) == "advice 200"
    assert _ablation_label({**on, "prefill": False, "advice_episodes": 50}) == (
        "no prefill, advice 50"
    )
    assert _ablation_label({**on, "advice": False, "advice_episodes": 50}) == "no advice"
