"""``uavtl report`` on imperfect run folders: a damaged final evaluation, a scratch run that
cannot be read beside one that can (the fixture's runs, copied and damaged)."""

from __future__ import annotations

import shutil

import pytest

from tests.report_fixtures import make_fixture_workdir
from uavtl_cli.report.collect import collect_runs
from uavtl_cli.report.tables import transfer_rows


@pytest.fixture(scope="module")
def fixture(tmp_path_factory):
    work = tmp_path_factory.mktemp("reportinputs")
    return work, make_fixture_workdir(work)


def test_a_damaged_final_evaluation_skips_the_run_with_a_note(fixture, tmp_path):
    """It was read as 'unfinished' in silence, where compare refused it."""
    work, runs = fixture
    mine = tmp_path / "w"
    shutil.copytree(work / "runs", mine / "runs")
    finished = next(r for r in runs if r.finished)
    (mine / "runs" / finished.name / "final_eval.json").write_text('{"rows": []}')
    infos, _, notes = collect_runs([mine])
    assert finished.name not in {i.run.name for i in infos}
    assert len(infos) == len(runs) - 1
    damaged = [n for n in notes if finished.name in n and "not a final evaluation" in n]
    assert damaged and "IndexError" in damaged[0], notes


def test_a_transfer_pairs_with_the_next_scratch_run_when_the_first_cannot_be_read(
    fixture, tmp_path
):
    """A second scratch run of the same settings, first by name, with an empty evals.csv: the
    report gave up on the pair instead of using the readable one."""
    work, runs = fixture
    mine = tmp_path / "w"
    shutil.copytree(work / "runs", mine / "runs")
    t = next(r for r in runs if r.kind == "transfer" and r.env == "urban")
    scratch = f"{t.env}-{t.algo}-mm-s{t.seed}"
    broken = mine / "runs" / f"a-{scratch}"  # sorts before the real one
    shutil.copytree(mine / "runs" / scratch, broken)
    (broken / "metrics" / "evals.csv").write_text("")
    infos, _, notes = collect_runs([mine])
    pairs, _ = transfer_rows(infos, notes)
    pair = next(p for p in pairs if p["run"] == t.name)
    assert pair["scratch_run"] == scratch
    assert any(f"a-{scratch}" in n for n in notes), notes


def test_runs_of_different_configurations_or_a_repeated_seed_are_flagged(fixture, tmp_path):
    """The report averages a group's runs as seeds of one configuration. A teacher of another
    configuration (benchmarks/paper_networks.yaml beside the default) or a second run of the
    same seed, in the same work directory, was averaged in silence."""
    import yaml

    work, runs = fixture
    mine = tmp_path / "w"
    shutil.copytree(work / "runs", mine / "runs")
    _, _, clean = collect_runs([mine])
    assert not any("pools runs" in n or "is counted" in n for n in clean), clean
    t = next(r for r in runs if r.kind == "teacher" and r.algo == "robust" and r.d_th == 10)
    other = mine / "runs" / f"{t.env}-robust-paper-s9"
    shutil.copytree(mine / "runs" / t.name, other)
    config = yaml.safe_load((other / "config.yaml").read_text())
    config["training"]["seed"] = 9  # a seed of its own: only the configuration differs
    config["training"]["policy_process"] = True  # speed only: not a difference
    config["training"]["robust"]["q_hidden"] = [64, 64, 32]
    config["training"]["robust"]["twin_constraint"] = False
    config["training"]["dueling"]["lr"] = 0.5  # the other algorithm's section: unused
    (other / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    repeat = mine / "runs" / f"{t.name}-again"
    shutil.copytree(mine / "runs" / t.name, repeat)
    _, _, notes = collect_runs([mine])
    pooled = [n for n in notes if "pools runs" in n]
    assert len(pooled) == 1, notes
    assert f"{t.env}/sub6/teacher/robust/-/10/-" in pooled[0]
    assert "robust.q_hidden, robust.twin_constraint (" in pooled[0]
    assert other.name in pooled[0] and t.name in pooled[0]
    assert "policy_process" not in pooled[0] and "dueling" not in pooled[0]
    counted = [n for n in notes if "is counted" in n]
    assert len(counted) == 1 and f"seed {t.seed} is counted 2 times" in counted[0], notes
    assert t.name in counted[0] and repeat.name in counted[0]
