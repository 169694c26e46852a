"""Older run folders in the current format (``config.migrate``).

The fixtures in tests/fixtures/format1/ were made by uavtl 0.1.0 (format 1, no
``format_version``; ``make_fixtures.py`` there): a robust and a dueling run stopped at their
first checkpoint, and the logs of the same runs trained without a stop. Resumed by this version
they must go on as 0.1.0 would have.
"""

from __future__ import annotations

import copy
import csv
import json
import shutil
from pathlib import Path

import pytest
import yaml

from tests.worlds import TINY_SCENARIO
from uavtl_cli.config.migrate import FORMAT_VERSION, REMOVED_SWITCHES, migrate
from uavtl_cli.config.scenario import resolve
from uavtl_cli.config.schema import Field
from uavtl_cli.config.training import TRAIN_SCHEMA, resolve_training
from uavtl_cli.errors import BadInputError
from uavtl_cli.maps.builder import build_city_map
from uavtl_cli.report.collect import flatten
from uavtl_cli.sim.world import world_from_city
from uavtl_cli.training.loop import Trainer
from uavtl_cli.training.runs import RunDir, write_run_files

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "format1"


def _dotted_keys(schema, prefix=""):
    for key, node in schema.items():
        if isinstance(node, Field):
            yield prefix + key
        else:
            yield from _dotted_keys(node, f"{prefix}{key}.")


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _same_rows(got: list[dict], want: list[dict]) -> None:
    """Equal logs: integers exactly, floats to 1e-9 relative (the same code path in float32)."""
    assert [r.keys() for r in got] == [r.keys() for r in want]
    for g, w in zip(got, want, strict=True):
        for key in w:
            want_value = pytest.approx(float(w[key]), rel=1e-9, abs=1e-12, nan_ok=True)
            assert float(g[key]) == want_value, key


@pytest.fixture(scope="module")
def tiny_world():
    scenario = resolve(TINY_SCENARIO, "test")
    return world_from_city(build_city_map(scenario), "sub6"), scenario


@pytest.mark.parametrize("algo", ["robust", "dueling"])
def test_a_format_1_run_resumes_as_0_1_0_would_have_gone_on(tmp_path, tiny_world, algo):
    world, scenario = tiny_world
    root = tmp_path / "runs" / algo
    shutil.copytree(FIXTURES / algo, root)
    raw = yaml.safe_load((root / "config.yaml").read_text())
    assert "format_version" not in raw  # made by 0.1.0
    run = RunDir(root)
    config = run.read_config()
    assert config["format_version"] == FORMAT_VERSION
    row = Trainer(run, config["training"], world, scenario["evaluation"]).train()
    expected = FIXTURES / f"{algo}-expected"
    for log in ("episodes.csv", "evals.csv", "select.csv"):
        _same_rows(_rows(root / "metrics" / log), _rows(expected / "metrics" / log))
    want = json.loads((expected / "final_eval.json").read_text())["rows"][0]
    same = [k for k in want if k not in ("wall_s", "run")]
    assert {k: row[k] for k in same} == {k: want[k] for k in same}


def test_migrate_gives_every_current_key_and_keeps_the_stored_values():
    stored = yaml.safe_load((FIXTURES / "robust" / "config.yaml").read_text())
    before = copy.deepcopy(stored)
    config = migrate(stored)
    assert stored == before  # the input is not changed
    assert set(flatten(config["training"])) == set(_dotted_keys(TRAIN_SCHEMA))
    kept = flatten(before["training"])
    for key, value in flatten(config["training"]).items():
        if key in kept:
            assert value == kept[key], key
    assert migrate(config) == config  # the current format is left as it is


def test_keys_an_old_run_lacks_get_the_values_it_was_trained_with():
    """A run made before a key existed was trained as the code behaved without it: one Q_D,
    uncut targets, raw positions, no failure price, constant rates (not today's defaults)."""
    training = resolve_training({"algo": "robust"})
    for key in ("twin_constraint", "cost_trace_cut", "failure_cost", "q_lr_end"):
        del training["robust"][key]
    del training["position_octaves"]
    migrated = migrate({"scenario": {}, "training": training, "band": "sub6"})["training"]
    robust = migrated["robust"]
    assert robust["twin_constraint"] is False and robust["cost_trace_cut"] is None
    assert robust["failure_cost"] == 0.0 and robust["q_lr_end"] is None
    assert migrated["position_octaves"] == 0
    assert robust["policy_lr_end"] == 1e-6  # present in the stored config: kept


@pytest.mark.parametrize("dotted", sorted(REMOVED_SWITCHES))
def test_a_removed_switch_is_dropped_when_off_and_refused_when_on(dotted):
    training = resolve_training({"algo": "robust"})
    *sections, key = dotted.split(".")
    node = training
    for part in sections:
        node = node[part]
    off = REMOVED_SWITCHES[dotted]
    node[key] = off[0] if off else 7
    migrated = migrate({"scenario": {}, "training": training, "band": "sub6"})["training"]
    assert dotted not in flatten(migrated)
    if off is None:  # inert alone: any value is dropped
        return
    on = {True: False, False: True}.get(off[0], "cosine" if isinstance(off[0], str) else 0.5)
    node[key] = on
    with pytest.raises(BadInputError, match=rf"^the run was trained with {dotted}: .*0\.1\.0"):
        migrate({"scenario": {}, "training": training, "band": "sub6"})


def test_a_removed_switch_in_a_run_folder_is_a_one_line_error(tmp_path):
    root = tmp_path / "runs" / "old"
    shutil.copytree(FIXTURES / "robust", root)
    raw = yaml.safe_load((root / "config.yaml").read_text())
    raw["training"]["robust"]["count_bonus"] = 2.0
    (root / "config.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(BadInputError) as info:
        RunDir(root).read_config()
    message = str(info.value)
    assert "\n" not in message and "robust.count_bonus: 2.0" in message and "0.1.0" in message


@pytest.mark.parametrize("version", [FORMAT_VERSION + 1, 0, "2", True])
def test_an_unknown_format_version_is_refused(version):
    with pytest.raises(BadInputError, match="format_version"):
        migrate({"format_version": version, "scenario": {}, "training": {}, "band": "sub6"})


def test_a_new_run_folder_records_the_current_format(tmp_path, tiny_world):
    _, scenario = tiny_world
    run = RunDir(tmp_path / "runs" / "new")
    training = resolve_training({"algo": "dueling"})
    write_run_files(run, {"scenario": scenario, "training": training, "band": "sub6"}, "x")
    raw = yaml.safe_load(run.config.read_text())
    assert raw["format_version"] == FORMAT_VERSION
    assert run.read_config()["training"] == training


def test_a_current_config_that_lacks_a_key_names_it(tmp_path, tiny_world):
    """A format-2 config holds every key; one deleted by hand is a one-line error, not a
    KeyError deep in training (a format-1 config gets the value its run was trained with)."""
    _, scenario = tiny_world
    run = RunDir(tmp_path / "runs" / "edited")
    training = resolve_training({"algo": "robust"})
    write_run_files(run, {"scenario": scenario, "training": training, "band": "sub6"}, "x")
    raw = yaml.safe_load(run.config.read_text())
    del raw["training"]["robust"]["twin_constraint"]
    run.config.write_text(yaml.safe_dump(raw))
    with pytest.raises(BadInputError, match=r"no 'training\.robust\.twin_constraint' key"):
        run.read_config()
    del raw["format_version"]  # the same file as 0.1.0 wrote it: the legacy value
    run.config.write_text(yaml.safe_dump(raw))
    assert run.read_config()["training"]["robust"]["twin_constraint"] is False
