"""``uavtl report``'s figure 6 (the radio maps beside a teacher's flights) from one real, tiny
training run: the mmWave panel's choice of run, run paths given relative to runs/, and a run
outside any work directory."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from tests.cli_helpers import run_uavtl
from tests.figure_checks import assert_figure
from tests.worlds import TINY_SCENARIO
from uavtl_cli.report.build import write_report
from uavtl_cli.report.collect import collect_runs
from uavtl_cli.training.runs import RunDir

SCENARIO = {**TINY_SCENARIO, "name": "highrise"}  # the name figure 6 looks for
SMALL = {
    "algo": "robust",
    "episodes": 6,
    "checkpoint_every": 6,
    "eval_every": 3,
    "eval_starts": 8,
    "final_eval_episodes": 10,
    "learning_starts": 40,
    "n_step": 3,
    "batch_size": 16,
    "robust": {
        "q_hidden": [16, 16],
        "policy_hidden": [32, 16],
        "init_steps": 20,
        "replay_size": 2000,
    },
}


@pytest.mark.slow
def test_figure_6_from_a_real_run(tmp_path):
    from uavtl_cli.config.scenario import resolve
    from uavtl_cli.config.training import resolve_training
    from uavtl_cli.training.api import run_training

    work = tmp_path / "w"
    teacher = RunDir(work / "runs" / "t")
    run_training(
        teacher,
        resolve(SCENARIO, "test"),
        resolve_training(SMALL, "test"),
        "sub6",
        "cpu",
        True,
        False,
    )
    result = write_report([work], work / "report", quiet=True)
    assert_figure(result["figures"]["fig6_radio_maps_highrise"])
    assert any("teacher t flown at mmwave" in n for n in result["notes"])
    # a (copied) mmwave transfer run is preferred for the mmwave panel
    shutil.copytree(teacher.root, work / "runs" / "tl")
    cfg_path = work / "runs" / "tl" / "config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["band"] = "mmwave"
    cfg["transfer"] = {
        "teacher": "t",
        "teacher_algo": "robust",
        "weights": True,
        "advice": True,
        "prefill": True,
    }
    cfg_path.write_text(yaml.safe_dump(cfg))
    result = write_report([work], work / "report", quiet=True)
    assert_figure(result["figures"]["fig6_radio_maps_highrise"])
    assert not any("flown at mmwave" in n for n in result["notes"])
    # runs named by relative paths from inside runs/ still live in the work directory
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work / "runs")
        infos, workdirs, _ = collect_runs([Path("t"), Path("tl")])
        assert [i.workdir for i in infos] == [work.resolve()] * 2
        assert collect_runs([Path(".")])[1] == [work.resolve()]
        result = write_report([Path("t"), Path("tl")], tmp_path / "rel", quiet=True)
    assert "fig6_radio_maps_highrise" not in result["skipped"]
    assert_figure(result["figures"]["fig6_radio_maps_highrise"])
    # a run outside any work directory finds its city map in the --workdir the user names
    loose = tmp_path / "loose" / "t"
    shutil.copytree(teacher.root, loose)
    res = run_uavtl("report", str(loose), "--out", str(tmp_path / "loose-report"), workdir=work)
    assert res.returncode == 0, res.stderr
    assert "skipped fig6" not in res.stdout, res.stdout
    assert_figure(tmp_path / "loose-report" / "figures" / "fig6_radio_maps_highrise.png")


def test_figure_6_flies_the_best_highrise_teacher():
    """The teacher whose flights figure 6 draws: a highrise sub6 teacher with a checkpoint,
    robust before dueling, at the scenario's own d_th, finished, then the highest success."""
    from types import SimpleNamespace

    from uavtl_cli.report.figures.radio import _pick_teacher

    def run(name, **kw):
        base = {"env": "highrise", "kind": "teacher", "has_checkpoint": True, "algo": "robust"}
        base.update(d_th=10, finished=True, final={"success_rate": 0.5}, name=name)
        return SimpleNamespace(**{**base, **kw})

    runs = [
        run("urban", env="urban", final={"success_rate": 0.99}),
        run("no-checkpoint", has_checkpoint=False, final={"success_rate": 0.99}),
        run("dueling", algo="dueling", final={"success_rate": 0.95}),
        run("other-budget", d_th=5, final={"success_rate": 0.9}),
        run("unfinished", finished=False, final=None),
        run("good", final={"success_rate": 0.8}),
        run("better", final={"success_rate": 0.85}),
    ]
    assert _pick_teacher(runs, lambda env: 10).name == "better"
    assert _pick_teacher(runs[:2], lambda env: 10) is None  # no highrise teacher to fly
    assert _pick_teacher(runs[2:3], lambda env: 10).name == "dueling"  # the only one left
