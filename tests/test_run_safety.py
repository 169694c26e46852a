"""Run folders survive bad input: ``--force`` replaces a run only once the new one's inputs
are checked, a resume never silently drops a run's history, and damaged logs, configs and
checkpoints are one-line errors that leave the files as they were."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from tests.cli_helpers import run_uavtl
from tests.test_training import SCENARIO, SMALL
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.maps.builder import build_city_map
from uavtl_cli.sim.world import world_from_city
from uavtl_cli.training.api import prepare_run
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir, clear_replaced, write_run_files


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _one_line_error(res, *needles: str) -> str:
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:"), res.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A finished 4-episode robust run ``run1`` of the tiny city, made through the CLI."""
    root = tmp_path_factory.mktemp("safety")
    scen = root / "tiny.yaml"
    scen.write_text(yaml.safe_dump(SCENARIO))
    small = root / "small.yaml"
    small.write_text(yaml.safe_dump({**SMALL, "episodes": 4}))
    work = root / "w"
    res = run_uavtl(
        "train", "--scenario", str(scen), "--config", str(small), "--quiet", workdir=work
    )
    assert res.returncode == 0, res.stderr
    return root, scen, small, work


def _copy_run(trained, tmp_path) -> tuple[Path, Path]:
    """A private copy of the trained work directory (tests below damage it)."""
    root, scen, small, work = trained
    mine = tmp_path / "w"
    shutil.copytree(work, mine)
    return mine, mine / "runs" / "run1"


def test_prepare_run_with_force_keeps_the_folder_until_cleared(tmp_path):
    (tmp_path / "runs" / "a").mkdir(parents=True)
    (tmp_path / "runs" / "a" / "keep.txt").write_text("x")
    run = prepare_run(tmp_path, "a", resume=False, force=True)
    assert run.replace and (run.root / "keep.txt").is_file()
    fresh = clear_replaced(run)
    assert not fresh.replace and not run.root.exists()


def test_force_replaces_a_run_only_after_its_inputs_are_checked(trained, tmp_path):
    _, scen, small, _ = trained
    work, run = _copy_run(trained, tmp_path)
    before = _snapshot(run)
    base = ["train", "--name", "run1", "--force", "--quiet"]

    res = run_uavtl(*base, "--scenario", str(scen), "--config", "missing.yaml", workdir=work)
    _one_line_error(res, "missing.yaml")
    assert _snapshot(run) == before

    # a city whose map cannot be written fails inside the run's setup, after the folder checks
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({**SCENARIO, "name": "other"}))
    (work / "cities" / "other-seed0.h5").mkdir(parents=True)
    res = run_uavtl(*base, "--scenario", str(other), "--config", str(small), workdir=work)
    _one_line_error(res, "is a folder")
    assert _snapshot(run) == before

    three = tmp_path / "three.yaml"
    three.write_text(yaml.safe_dump({**SMALL, "episodes": 3}))
    res = run_uavtl(*base, "--scenario", str(scen), "--config", str(three), workdir=work)
    assert res.returncode == 0, res.stderr
    rows = (run / "metrics" / "episodes.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 3  # the header and the new run's three episodes


def test_resume_refuses_a_run_whose_checkpoint_is_gone(trained, tmp_path):
    work, run = _copy_run(trained, tmp_path)
    (run / "checkpoints" / "latest.pt").unlink()
    before = _snapshot(run)
    res = run_uavtl("train", "--name", "run1", "--resume", "--quiet", workdir=work)
    _one_line_error(res, "latest.pt is missing", "--force")
    assert _snapshot(run) == before


@pytest.mark.parametrize(
    "text",
    ["- a\n- b\n", "", "band: sub6\ntraining: {algo: robust}\n", "scenario: {}\ntraining: 3\n"],
)
def test_a_damaged_run_config_is_one_line(trained, tmp_path, text):
    work, run = _copy_run(trained, tmp_path)
    (run / "config.yaml").write_text(text)
    before = _snapshot(run)
    for args in (
        ["eval", "--run", "run1", "--episodes", "5"],
        ["train", "--name", "run1", "--resume"],
    ):
        _one_line_error(run_uavtl(*args, workdir=work), "config.yaml", "damaged run config")
    (run / "config.yaml").write_bytes(b"\xff\xfe\x00 binary")
    _one_line_error(run_uavtl("eval", "--run", "run1", workdir=work), "not UTF-8")
    assert _snapshot(run).keys() == before.keys()


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--run", "run1", "--band", "mmwave"], "drop --band"),
        (["--run", "run1", "--env", "urban"], "drop --env"),
        (["--run", "run1", "--map", "x.h5"], "drop --map"),
        (["--run", "run1", "--policy", "oracle"], "--run and --policy exclude each other"),
        (["--env", "urban"], "--policy"),  # every run in the work directory: its own city
    ],
)
def test_eval_refuses_options_it_would_ignore(trained, extra, needle):
    _, _, _, work = trained
    _one_line_error(run_uavtl("eval", *extra, workdir=work), needle)


@pytest.fixture(scope="module")
def world():
    cfg = resolve(SCENARIO, "test")
    return world_from_city(build_city_map(cfg), "sub6"), cfg


def _trainer(root: Path, world, algo: str) -> Trainer:
    w, scenario = world
    run = RunDir(root)
    tcfg = resolve_training({**SMALL, "algo": algo})
    if not run.config.exists():
        write_run_files(
            run, {"scenario": scenario, "training": tcfg, "band": "sub6", "env": "tiny"}, "x"
        )
    return Trainer(run, tcfg, w, scenario["evaluation"])


def test_a_run_killed_before_its_first_checkpoint_restarts(tmp_path, world):
    # checkpoint_every is 5: three logged episodes and no checkpoint is a run to redo
    _trainer(tmp_path / "a", world, "robust").train(stop_after=3)
    assert not (tmp_path / "a" / "checkpoints" / "latest.pt").exists()
    assert _trainer(tmp_path / "a", world, "robust").restore() == 0


def test_a_lost_checkpoint_or_a_damaged_log_stops_the_resume(tmp_path, world):
    root = tmp_path / "a"
    _trainer(root, world, "robust").train(stop_after=7)  # the checkpoint of episode 5
    run = RunDir(root)
    saved = run.checkpoint.read_bytes()
    log = run.episodes_csv.read_bytes()

    run.episodes_csv.write_bytes(log + b"\xff\xfe garbage\n")
    with pytest.raises(BadInputError, match="damaged run log"):
        _trainer(root, world, "robust").restore()
    assert run.episodes_csv.read_bytes() == log + b"\xff\xfe garbage\n"

    run.episodes_csv.write_bytes(log)
    run.checkpoint.unlink()
    with pytest.raises(BadInputError, match="missing but its logs hold 7 episodes"):
        _trainer(root, world, "robust").restore()
    assert run.episodes_csv.read_bytes() == log
    run.checkpoint.write_bytes(saved)
    assert _trainer(root, world, "robust").restore() == 5


def test_a_checkpoint_of_another_algorithm_is_one_line(tmp_path, world):
    _trainer(tmp_path / "robust", world, "robust").train(stop_after=5)
    _trainer(tmp_path / "dueling", world, "dueling").train(stop_after=5)
    dueling = RunDir(tmp_path / "dueling").checkpoint
    shutil.copyfile(dueling, RunDir(tmp_path / "robust").checkpoint)
    with pytest.raises(BadInputError, match="does not fit this run's agent"):
        _trainer(tmp_path / "robust", world, "robust").restore()


def test_a_training_config_with_a_key_given_twice_is_refused(tmp_path):
    dup = tmp_path / "dup.yaml"
    dup.write_text("episodes: 100\nseed: 1\nepisodes: 5000\n")
    res = run_uavtl("train", "--config", str(dup), "--quiet", workdir=tmp_path / "w")
    _one_line_error(res, "dup.yaml", "duplicate key 'episodes'")
    assert not (tmp_path / "w" / "runs").exists()
