"""Run folders survive bad input: ``--force`` replaces a run only once the new one's inputs
are checked, a resume never silently drops a run's history, and damaged logs, configs and
checkpoints are one-line errors that leave the files as they were."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from tests.cli_helpers import run_uavtl
from tests.run_helpers import copy_run, make_trained, one_line_error, snapshot
from tests.test_training import SCENARIO, SMALL
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.training import resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.maps.builder import build_city_map
from uavtl_cli.sim.world import world_from_city
from uavtl_cli.training.api import prepare_run
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir, clear_replaced, write_run_files


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    return make_trained(tmp_path_factory)


def test_prepare_run_with_force_keeps_the_folder_until_cleared(tmp_path):
    (tmp_path / "runs" / "a").mkdir(parents=True)
    (tmp_path / "runs" / "a" / "config.yaml").write_text("a run's")  # --force replaces runs only
    (tmp_path / "runs" / "a" / "keep.txt").write_text("x")
    run = prepare_run(tmp_path, "a", resume=False, force=True)
    assert run.replace and (run.root / "keep.txt").is_file()
    fresh = clear_replaced(run)
    assert not fresh.replace and not run.root.exists()


@pytest.mark.slow
def test_force_replaces_a_run_only_after_its_inputs_are_checked(trained, tmp_path):
    _, scen, small, _ = trained
    work, run = copy_run(trained, tmp_path)
    before = snapshot(run)
    base = ["train", "--name", "run1", "--force", "--quiet"]

    res = run_uavtl(*base, "--scenario", str(scen), "--config", "missing.yaml", workdir=work)
    one_line_error(res, "missing.yaml")
    assert snapshot(run) == before

    # a city whose map cannot be written fails inside the run's setup, after the folder checks
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({**SCENARIO, "name": "other"}))
    (work / "cities" / "other-seed0.h5").mkdir(parents=True)
    res = run_uavtl(*base, "--scenario", str(other), "--config", str(small), workdir=work)
    one_line_error(res, "is a folder")
    assert snapshot(run) == before

    three = tmp_path / "three.yaml"
    three.write_text(yaml.safe_dump({**SMALL, "episodes": 3}))
    res = run_uavtl(*base, "--scenario", str(scen), "--config", str(three), workdir=work)
    assert res.returncode == 0, res.stderr
    rows = (run / "metrics" / "episodes.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 3  # the header and the new run's three episodes


@pytest.mark.slow
def test_resume_refuses_a_run_whose_checkpoint_is_gone(trained, tmp_path):
    work, run = copy_run(trained, tmp_path)
    (run / "checkpoints" / "latest.pt").unlink()
    before = snapshot(run)
    res = run_uavtl("train", "--name", "run1", "--resume", "--quiet", workdir=work)
    one_line_error(res, "latest.pt is missing", "--force")
    assert snapshot(run) == before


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
@pytest.mark.slow
def test_eval_refuses_options_it_would_ignore(trained, extra, needle):
    _, _, _, work = trained
    one_line_error(run_uavtl("eval", *extra, workdir=work), needle)


@pytest.mark.slow
def test_eval_of_every_run_skips_one_it_cannot_load(trained, tmp_path):
    """With no run named, a damaged run and one without a checkpoint yet are skipped with a
    warning each (as ``report`` does); a named one, or none loadable, is an error."""
    work, run = copy_run(trained, tmp_path)
    shutil.copytree(run, run.with_name("run2"))
    (run.with_name("run2") / "config.yaml").write_text("- not a config\n")
    shutil.copytree(run, run.with_name("run3"))
    (run.with_name("run3") / "checkpoints" / "latest.pt").unlink()
    res = run_uavtl("eval", "--episodes", "5", "--out", str(tmp_path / "ev"), workdir=work)
    assert res.returncode == 0, res.stderr
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 2, res.stderr
    assert "run2" in res.stderr and "damaged run config" in res.stderr
    assert "run 'run3' has no checkpoint yet" in res.stderr
    rows = json.loads((tmp_path / "ev" / "eval.json").read_text())["rows"]
    assert [r["run"] for r in rows if r.get("run")] == ["run1"]

    one_line_error(run_uavtl("eval", "--run", "run2", workdir=work), "damaged run config")
    shutil.rmtree(run)
    res = run_uavtl("eval", "--episodes", "5", workdir=work)
    one_line_error(res, "no run in", "could be evaluated", "(and 1 more runs)")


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


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_checkpoint_of_another_algorithm_is_one_line(tmp_path, world):
    _trainer(tmp_path / "robust", world, "robust").train(stop_after=5)
    _trainer(tmp_path / "dueling", world, "dueling").train(stop_after=5)
    dueling = RunDir(tmp_path / "dueling").checkpoint
    shutil.copyfile(dueling, RunDir(tmp_path / "robust").checkpoint)
    with pytest.raises(BadInputError, match="does not fit this run's agent"):
        _trainer(tmp_path / "robust", world, "robust").restore()


@pytest.mark.slow
def test_a_training_config_with_a_key_given_twice_is_refused(tmp_path):
    dup = tmp_path / "dup.yaml"
    dup.write_text("episodes: 100\nseed: 1\nepisodes: 5000\n")
    res = run_uavtl("train", "--config", str(dup), "--quiet", workdir=tmp_path / "w")
    one_line_error(res, "dup.yaml", "duplicate key 'episodes'")
    assert not (tmp_path / "w" / "runs").exists()


# ----------------------------------------------------------------------------- second audit


def _fake_factory(write_checkpoint: bool, exc: BaseException):
    """A trainer factory whose trainer fails after the run files are written (optionally after
    writing a checkpoint): what a late failure of a real run looks like to ``replacing``."""

    class Failing:
        def __init__(self, run, *args, **kwargs):
            self.run = run

        def train(self, on_episode=None):
            if write_checkpoint:
                self.run.checkpoint.parent.mkdir(parents=True, exist_ok=True)
                self.run.checkpoint.write_bytes(b"new")
            raise exc

    return Failing


def _replace_run1(work: Path, stored: dict, factory) -> None:
    """``--force`` over run1 with the stored settings and ``factory``'s trainer."""
    from uavtl_cli.training.api import run_training

    target = prepare_run(work, "run1", resume=False, force=True)
    run_training(
        target, stored["scenario"], stored["training"], "sub6", "cpu", True, False, factory
    )


@pytest.mark.slow
@pytest.mark.parametrize("exc", [RuntimeError("late"), KeyboardInterrupt()])
def test_a_replacement_that_fails_before_its_first_checkpoint_puts_the_old_run_back(
    trained, tmp_path, exc
):
    work, run = copy_run(trained, tmp_path)
    before = snapshot(run)
    stored = RunDir(run).read_config()
    with pytest.raises(type(exc)):
        _replace_run1(work, stored, _fake_factory(False, exc))
    assert snapshot(run) == before
    assert not (work / "runs" / ".run1.replaced").exists()

    # once the new run has a checkpoint it is the run, and the old one is gone
    with pytest.raises(RuntimeError):
        _replace_run1(work, stored, _fake_factory(True, RuntimeError("after a checkpoint")))
    assert (run / "checkpoints" / "latest.pt").read_bytes() == b"new"
    assert not (work / "runs" / ".run1.replaced").exists()


@pytest.mark.slow
def test_a_replacement_drops_the_old_run_at_its_first_checkpoint(trained, tmp_path):
    """The old run is kept until the new one has a checkpoint, not until the new one ends:
    a long replacement does not hold two runs on disk, and a kill after the first checkpoint
    leaves no backup that blocks the next --force."""
    from uavtl_cli.training.loop import Trainer

    work, run = copy_run(trained, tmp_path)
    stored = RunDir(run).read_config()
    backup = work / "runs" / ".run1.replaced"
    seen = []

    class Watching(Trainer):
        def train(self, on_episode=None):
            def watch(finished, row, recent):
                seen.append((finished, self.run.checkpoint.is_file(), backup.exists()))
                if on_episode is not None:
                    on_episode(finished, row, recent)

            return super().train(on_episode=watch)

    every_two = {**stored, "training": {**stored["training"], "checkpoint_every": 2}}
    _replace_run1(work, every_two, Watching)
    assert seen[0] == (1, False, True)  # no checkpoint yet: the old run is kept
    assert [ep for ep, has_checkpoint, _ in seen if has_checkpoint] == [2, 3, 4]
    assert not any(kept for _, has_checkpoint, kept in seen if has_checkpoint)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        (lambda run: (run / "metrics" / "episodes.csv").write_text("a,b,c\n"), "no column"),
        (lambda run: (run / "metrics" / "episodes.csv").write_text(""), "holds 0 of the 4"),
        (lambda run: (run / "metrics" / "episodes.csv").unlink(), "holds 0 of the 4"),
        (lambda run: (run / "metrics" / "evals.csv").write_text("garbage\n"), "evals.csv"),
    ],
)
@pytest.mark.slow
def test_resume_refuses_logs_that_do_not_reach_the_checkpoint(trained, tmp_path, damage, needle):
    work, run = copy_run(trained, tmp_path)
    damage(run)
    before = snapshot(run)
    res = run_uavtl("train", "--name", "run1", "--resume", "--quiet", workdir=work)
    one_line_error(res, needle)
    assert snapshot(run) == before


@pytest.mark.slow
def test_train_resume_refuses_a_transfer_run_and_a_band(trained, tmp_path):
    work, run = copy_run(trained, tmp_path)
    res = run_uavtl("train", "--name", "run1", "--resume", "--band", "mmwave", workdir=work)
    one_line_error(res, "--band (stored 'sub6', given 'mmwave')")
    again = ("train", "--name", "run1", "--resume", "--band", "sub6", "--quiet")
    res = run_uavtl(*again, workdir=work)
    assert res.returncode == 0, res.stderr  # the run's own band: the original command resumes
    config = yaml.safe_load((run / "config.yaml").read_text())
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "transfer": {"teacher": "t"}}))
    res = run_uavtl("train", "--name", "run1", "--resume", workdir=work)
    one_line_error(res, "is a transfer run", "uavtl transfer --name run1 --resume")


def test_a_mistyped_policy_process_switch_is_refused(tmp_path, monkeypatch):
    """UAVTL_POLICY_PROCESS=yes was ignored in silence (only 0 and 1 mean anything)."""
    monkeypatch.setenv("UAVTL_POLICY_PROCESS", "yes")
    res = run_uavtl("eval", "--policy", "oracle", workdir=tmp_path / "w")
    one_line_error(res, "UAVTL_POLICY_PROCESS='yes'", "0 (off) or 1 (on)")


@pytest.mark.slow
@pytest.mark.parametrize(
    "args",
    [
        ["eval", "--policy", "oracle", "--d-th", "1000000000000"],
        ["eval", "--policy", "oracle", "--episodes", "100000000000"],
        ["eval", "--policy", "oracle", "--checkpoint", "best"],
        ["plot-paths", "--out", "paths.txt"],
        ["reproduce", "--dry-run", "--seeds", "100000000"],
        ["reproduce", "--dry-run", "--ray-address", "auto"],  # without --backend ray
        ["report", "--out", ""],  # Path("") is the current folder: the report went there
        ["train", "--workdir", ""],
        ["train", "--env", "urban", "--scenario", "x.yaml"],
    ],
)
def test_options_out_of_range_or_meaningless_are_refused(tmp_path, args):
    res = run_uavtl(*args, workdir=tmp_path / "w", timeout=60)
    one_line_error(res)
    assert not (tmp_path / "w" / "cities").exists()  # refused before any city is built


@pytest.mark.slow
def test_plot_city_keeps_a_file_that_is_not_a_png(trained, tmp_path):
    work, _ = copy_run(trained, tmp_path)
    city_map = work / "cities" / "tiny-seed0.h5"
    before = city_map.read_bytes()
    (tmp_path / "map.png").write_bytes(before)  # a map under a .png name
    for out in (tmp_path / "map.png", city_map):
        res = run_uavtl("plot-city", "--map", str(city_map), "--out", str(out), workdir=work)
        one_line_error(res, "--out")
    assert city_map.read_bytes() == before == (tmp_path / "map.png").read_bytes()


def test_the_gymnasium_env_checks_its_band_first_and_reads_uavtl_workdir(tmp_path, monkeypatch):
    from uavtl_cli.sim.env import load_world

    scen = tmp_path / "tiny.yaml"
    scen.write_text(yaml.safe_dump(SCENARIO))
    monkeypatch.setenv("UAVTL_WORKDIR", str(tmp_path / "w"))
    with pytest.raises(BadInputError, match="unknown band 'xband'"):
        load_world(band="xband", scenario=scen)
    assert not (tmp_path / "w").exists()
    world = load_world(band="mmwave", scenario=scen)
    assert world.band == "mmwave" and (tmp_path / "w" / "cities" / "tiny-seed0.h5").is_file()


def test_transfer_numbers_must_be_finite_and_in_range():
    from uavtl_cli.config.transfer_options import check_transfer_numbers

    check_transfer_numbers({"noise_std": 0.0, "theta_m": 20.0, "prefill_episodes": 250})
    for bad in (
        {"noise_std": float("inf")},
        {"noise_std": float("nan")},
        {"theta_m": 1e300},
        {"theta_m": 0.0},
        {"policy_temperature": float("inf")},
        {"prefill_episodes": 10**12},
    ):
        with pytest.raises(BadInputError, match="must be finite"):
            check_transfer_numbers(bad)


# ----------------------------------------------------------------------------- third audit


@pytest.mark.slow
def test_a_replacement_cut_short_keeps_its_backup_and_says_so(trained, tmp_path):
    """After a SIGKILL mid-replacement, runs/.run1.replaced holds the old run: a second --force
    must not delete it, and listing the runs must not trip over it."""
    _, scen, small, _ = trained
    work, run = copy_run(trained, tmp_path)
    backup = work / "runs" / ".run1.replaced"
    shutil.copytree(run, backup)
    before = snapshot(backup)
    res = run_uavtl(
        "train",
        "--scenario",
        str(scen),
        "--config",
        str(small),
        "--name",
        "run1",
        "--force",
        workdir=work,
    )
    one_line_error(res, ".run1.replaced holds the old run")
    assert snapshot(backup) == before
    from uavtl_cli.training.runs import existing_runs

    assert existing_runs(work) == ["run1"]


@pytest.mark.slow
def test_transfer_to_the_teachers_own_name_is_refused(trained, tmp_path):
    work, run = copy_run(trained, tmp_path)
    before = snapshot(run)
    res = run_uavtl("transfer", "--teacher", "run1", "--name", "run1", "--force", workdir=work)
    one_line_error(res, "the teacher's own run")
    assert snapshot(run) == before


def test_learner_overrides_are_validated_like_a_training_config():
    from uavtl_cli.config.transfer_options import check_transfer_numbers
    from uavtl_cli.transfer.api import learner_config

    teacher = resolve_training({"algo": "dueling"})
    for kwargs in (
        {"overrides": {"episodes": 10**20}},
        {"overrides": {"seed": -1}},
        {"overrides": {}, "epsilon_start": float("nan")},
    ):
        with pytest.raises(BadInputError):
            learner_config(teacher, weights=True, **kwargs)
    assert learner_config(teacher, {"episodes": 7}, True, epsilon_start=0.3)["episodes"] == 7
    for bad in ({"policy_temperature": 1e-300}, {"advice_episodes": 10**20}):
        with pytest.raises(BadInputError, match="must be finite"):
            check_transfer_numbers(bad)


@pytest.mark.slow
def test_a_run_in_use_by_another_process_is_refused(trained, tmp_path):
    """A second process on a run that one is training (a --resume typed in another terminal)
    is refused before it touches the folder; the lock goes when its holder ends."""
    import os

    from uavtl_cli.training.runs import run_lock

    work, run = copy_run(trained, tmp_path)
    before = snapshot(run)
    with run_lock(run):  # this test process plays the training one
        for args in (
            ["train", "--name", "run1", "--resume"],
            ["train", "--name", "run1", "--force", "--scenario", str(trained[1])],
        ):
            res = run_uavtl(*args, workdir=work)
            one_line_error(res, "run 'run1' is in use by another uavtl process", str(os.getpid()))
        assert snapshot(run) == before
    res = run_uavtl("train", "--name", "run1", "--resume", "--quiet", workdir=work)
    assert res.returncode == 0, res.stderr  # finished already: the resume has nothing to do


def test_a_run_made_while_the_command_started_is_not_overwritten(tmp_path):
    """prepare_run saw no folder; another process made the run before the lock was taken."""
    from uavtl_cli.training.api import run_training

    run = prepare_run(tmp_path, "a", resume=False, force=False)
    run.root.mkdir(parents=True)
    (run.root / "config.yaml").write_text("theirs")
    scenario = resolve(SCENARIO, "test")
    with pytest.raises(BadInputError, match="just created by another uavtl process"):
        run_training(run, scenario, resolve_training(SMALL), "sub6", "cpu", True, False)
    assert (run.root / "config.yaml").read_text() == "theirs"


@pytest.mark.slow
def test_force_replaces_runs_only(trained, tmp_path):
    """A folder under runs/ with files but no config.yaml is not a run: --force deleted it."""
    _, scen, small, _ = trained
    work = tmp_path / "w"
    notes = work / "runs" / "D" / "mynotes.txt"
    notes.parent.mkdir(parents=True)
    notes.write_text("mine")
    (work / "runs" / "F").write_text("a file")
    base = ["train", "--force", "--scenario", str(scen), "--config", str(small), "--quiet"]
    one_line_error(run_uavtl(*base, "--name", "D", workdir=work), "no config.yaml", "runs only")
    one_line_error(run_uavtl(*base, "--name", "F", workdir=work), "is a file, not a run folder")
    assert notes.read_text() == "mine" and (work / "runs" / "F").read_text() == "a file"
    (work / "runs" / "E").mkdir()  # an empty folder holds nothing to lose
    assert run_uavtl(*base, "--name", "E", workdir=work).returncode == 0
    other = tmp_path / "w2"
    other.mkdir()
    (other / "runs").write_text("not a folder")
    one_line_error(run_uavtl(*base, workdir=other), "is a file, not a folder")


def test_report_of_a_missing_folder_makes_nothing(tmp_path):
    """It made an empty ./report before it failed."""
    from tests.cli_helpers import uavtl

    res = uavtl(tmp_path / "w", "report", tmp_path / "nowhere", cwd=tmp_path)
    one_line_error(res, "no such run folder or work directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
