"""A run's stored ``config.yaml`` read back: a damaged one or a wrong value in it is a
one-line error, an old run's config (keys added or dropped since) still resumes and
evaluates, and the library's resume functions refuse the other kind of run."""

from __future__ import annotations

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
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir, write_run_files


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    return make_trained(tmp_path_factory)


@pytest.fixture(scope="module")
def world():
    cfg = resolve(SCENARIO, "test")
    return world_from_city(build_city_map(cfg), "sub6"), cfg


@pytest.mark.slow
@pytest.mark.parametrize(
    "text",
    ["- a\n- b\n", "", "band: sub6\ntraining: {algo: robust}\n", "scenario: {}\ntraining: 3\n"],
)
@pytest.mark.slow
def test_a_damaged_run_config_is_one_line(trained, tmp_path, text):
    work, run = copy_run(trained, tmp_path)
    (run / "config.yaml").write_text(text)
    before = snapshot(run)
    for args in (
        ["eval", "--run", "run1", "--episodes", "5"],
        ["train", "--name", "run1", "--resume"],
    ):
        one_line_error(run_uavtl(*args, workdir=work), "config.yaml", "damaged run config")
    (run / "config.yaml").write_bytes(b"\xff\xfe\x00 binary")
    one_line_error(run_uavtl("eval", "--run", "run1", workdir=work), "not UTF-8")
    assert snapshot(run).keys() == before.keys()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda c: c["scenario"].update(area_m=-1), "scenario: key 'area_m'"),
        (lambda c: c["scenario"].pop("mission"), "no 'scenario.mission' section"),
        (lambda c: c["scenario"]["sites"].update(positions_m=[[1e6, 0]]), "outside"),
        (lambda c: c["training"]["robust"].update(q_hidden="abc"), "robust.q_hidden"),
        (lambda c: c["training"].update(batch_size=0), "training: key 'batch_size'"),
        (lambda c: c["training"].pop("dueling"), "no 'training.dueling' section"),
        # keys every run has held: deleted by hand (each was a KeyError later)
        (lambda c: c["scenario"]["bands"].pop("mmwave"), "no 'scenario.bands.mmwave"),
        (lambda c: c["scenario"]["bands"]["sub6"].pop("fading"), "bands.sub6.fading"),
        (lambda c: c["scenario"]["mission"].pop("failure_budget"), "mission.failure_budget"),
        (lambda c: c["training"]["robust"].pop("q_hidden"), "no 'training.robust.q_hidden' key"),
        (lambda c: c["training"].pop("batch_size"), "no 'training.batch_size' key"),
        (lambda c: c.update(transfer={"teacher": 123}), "transfer.teacher is not a run name"),
        (lambda c: c.update(transfer={"teacher": "t", "advice": "no"}), "transfer.advice"),
        (lambda c: c.update(transfer={"teacher": "t", "teacher_algo": ["x"]}), "teacher_algo"),
        (lambda c: c.update(transfer={"teacher": "t", "memory_capacity": 1e13}), "memory"),
    ],
)
@pytest.mark.slow
def test_a_wrong_value_in_a_stored_config_is_one_line(trained, tmp_path, edit, needle):
    """A value edited by hand into a run's config.yaml is named before anything runs on it
    (it crashed with an internal error deep in training or evaluation)."""
    work, run = copy_run(trained, tmp_path)
    config = yaml.safe_load((run / "config.yaml").read_text())
    edit(config)
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    before = snapshot(run)
    for args in (
        ["eval", "--run", "run1", "--episodes", "5"],
        ["train", "--name", "run1", "--resume"],
    ):
        one_line_error(run_uavtl(*args, workdir=work), "damaged run config", needle)
    assert snapshot(run) == before


@pytest.mark.slow
def test_a_stored_config_keeps_keys_the_schema_dropped_and_lacks_keys_it_added(trained, tmp_path):
    """Older runs (format 1): a key the schema no longer has is skipped by the checks, one added
    since is not required and takes the value the run was trained with; the values the run
    reads are its own."""
    work, run = copy_run(trained, tmp_path)
    config = yaml.safe_load((run / "config.yaml").read_text())
    del config["format_version"]
    config["training"]["robust"]["a_key_of_long_ago"] = 1
    del config["training"]["long_start_share"]
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    read = RunDir(run).read_config()
    assert read["training"]["robust"]["a_key_of_long_ago"] == 1
    assert read["training"]["long_start_share"] == 0.0  # uniform starts, as before the key
    assert read["scenario"] == config["scenario"] and read["band"] == config["band"]
    for key, value in config["training"]["robust"].items():
        assert read["training"]["robust"][key] == value, key


@pytest.mark.slow
def test_a_run_made_before_position_features_resumes_and_evaluates(tmp_path, world):
    """A run made before ``position_octaves`` existed used the raw position; its stored config
    lacks the key. Resume and eval both build that agent (resume crashed with KeyError)."""
    w, scenario = world
    run = RunDir(tmp_path / "w" / "runs" / "run1")
    tcfg = resolve_training({**SMALL, "episodes": 9, "position_octaves": 0})
    write_run_files(run, {"scenario": scenario, "training": tcfg, "band": "sub6"}, "x")
    Trainer(run, tcfg, w, scenario["evaluation"]).train(stop_after=7)  # checkpoint at 5
    config = yaml.safe_load(run.config.read_text())
    del config["training"]["position_octaves"]
    del config["format_version"]  # as uavtl 0.1.0 wrote it
    run.config.write_text(yaml.safe_dump(config, sort_keys=False))
    work = tmp_path / "w"
    res = run_uavtl("train", "--name", "run1", "--resume", "--quiet", workdir=work)
    assert res.returncode == 0, res.stderr
    assert len((run.root / "metrics" / "episodes.csv").read_text().splitlines()) == 1 + 9
    res = run_uavtl("eval", "--run", "run1", "--episodes", "5", workdir=work)
    assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_the_library_resumes_refuse_the_other_kind_of_run(trained, tmp_path):
    """``resume_training`` and ``resume_transfer`` (what ``--resume`` calls) each refuse the
    other's runs before touching them."""
    from uavtl_cli.training.api import resume_training
    from uavtl_cli.transfer.api import resume_transfer

    work, run = copy_run(trained, tmp_path)
    before = snapshot(run)
    with pytest.raises(BadInputError, match="not a transfer run"):
        resume_transfer(RunDir(run))
    config = yaml.safe_load((run / "config.yaml").read_text())
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "transfer": {"teacher": "t"}}))
    with pytest.raises(BadInputError, match="is a transfer run"):
        resume_training(RunDir(run))
    assert snapshot(run).keys() == before.keys()
