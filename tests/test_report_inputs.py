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
    """It was read as 'unfinished' in silence, where eval --compare refused it."""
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
