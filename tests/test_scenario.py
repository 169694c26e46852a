"""Scenario loading: every shipped file resolves; every kind of bad key names file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavtl_cli.config.scenario import (
    config_hash,
    load_scenario,
    resolve,
    shipped_envs,
    with_overrides,
)
from uavtl_cli.config.schema import markdown_table
from uavtl_cli.errors import BadInputError

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_scenarios():
    assert set(shipped_envs()) >= {"suburban", "urban", "dense_urban", "highrise", "snarm_2km"}
    for env in shipped_envs():
        cfg = load_scenario(env)
        assert cfg["name"] == env


def test_snarm_preset_matches_issue():
    cfg = load_scenario("snarm_2km")
    assert cfg["area_m"] == 2000.0 and cfg["cell_size_m"] == 10.0
    assert (
        cfg["sites"]["positions_m"][1] == [1577.4, 1333.0] and len(cfg["sites"]["positions_m"]) == 7
    )
    assert (cfg["city"]["alpha"], cfg["city"]["beta"], cfg["city"]["gamma_m"]) == (0.3, 300.0, 50.0)
    sub6 = cfg["bands"]["sub6"]
    assert sub6["tx_power_dbm"] == 20.0 and sub6["array"]["tilt_deg"] == 10.0
    assert sub6["fading"]["los"] == {"model": "rician", "k_db": 15.0, "m": 3.0}
    assert cfg["map"]["association"] == "min_outage" and cfg["map"]["noise"] is False
    assert cfg["map"]["samples"] == 1000


def test_defaults_follow_spec_section_4():
    cfg = load_scenario("highrise")
    sub6, mm = cfg["bands"]["sub6"], cfg["bands"]["mmwave"]
    assert (sub6["frequency_ghz"], sub6["bandwidth_mhz"]) == (2.0, 10.0)
    assert (mm["frequency_ghz"], mm["bandwidth_mhz"], mm["noise_dbm"]) == (28.0, 100.0, -90.0)
    assert sub6["array"]["tilt_deg"] == 10.0 and mm["array"]["tilt_deg"] == -10.0
    assert cfg["map"]["samples"] == 5000 and cfg["map"]["outage_threshold"] == 0.9


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        ({"citty": {}}, "unknown key 'citty'"),
        ({"city": {"alfa": 0.3}}, "unknown key 'city.alfa'"),
        ({"city": {"alpha": "lots"}}, "key 'city.alpha': expected a number"),
        ({"city": {"alpha": 2.0}}, "key 'city.alpha': 2 is out of range"),
        ({"city": {"jitter": "yes"}}, "key 'city.jitter': expected true or false"),
        ({"cell_size_m": -5}, "key 'cell_size_m': -5 is out of range"),
        ({"map": {"samples": 0}}, "key 'map.samples': 0 is out of range"),
        ({"map": {"samples": 2.5}}, "key 'map.samples': expected a whole number"),
        ({"map": {"association": "nearest"}}, "'nearest' is not one of max_sinr, min_outage"),
        ({"sites": {"positions_m": [[1, 2, 3]]}}, "key 'sites.positions_m[0]': expected an [x, y]"),
        ({"sites": {"positions_m": [[5000, 2]]}}, "lies outside the 1000 m area"),
        ({"bands": {"lte": {}}}, "unknown key 'bands.lte'"),
        (
            {"bands": {"sub6": {"fading": {"los": {"model": "weibull"}}}}},
            "bands.sub6.fading.los.model",
        ),
        ({"city": 3}, "key 'city': expected a mapping"),
        ({"city": {"height_cap_m": None}}, None),
        ({"city": {"alpha": None}}, "must not be null"),
    ],
)
def test_validation_names_file_and_key(data, fragment):
    if fragment is None:
        assert resolve(data, "f.yaml")["city"]["height_cap_m"] is None
        return
    with pytest.raises(BadInputError) as err:
        resolve(data, "f.yaml")
    assert str(err.value).startswith("f.yaml: ")
    assert fragment in str(err.value)
    assert err.value.exit_code == 2


def test_yaml_file_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("city: [unclosed\n")
    with pytest.raises(BadInputError, match=r"bad.yaml: malformed YAML \(line"):
        load_scenario(path=bad)
    listing = tmp_path / "list.yaml"
    listing.write_text("- 1\n- 2\n")
    with pytest.raises(BadInputError, match="top level must be a mapping"):
        load_scenario(path=listing)
    with pytest.raises(BadInputError, match="cannot read scenario file"):
        load_scenario(path=tmp_path / "missing.yaml")
    with pytest.raises(BadInputError, match="unknown env 'nowhere'"):
        load_scenario("nowhere")
    # yaml.safe_load: no arbitrary objects
    evil = tmp_path / "evil.yaml"
    evil.write_text("name: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(BadInputError, match="malformed YAML"):
        load_scenario(path=evil)


def test_overrides_and_hash():
    cfg = load_scenario("urban")
    other = with_overrides(cfg, {"map.samples": 100, "seed": 4})
    assert other["map"]["samples"] == 100 and other["seed"] == 4 and cfg["map"]["samples"] == 5000
    assert config_hash(other) != config_hash(cfg)
    assert config_hash(with_overrides(cfg, {"description": "x"})) == config_hash(cfg)
    assert config_hash(with_overrides(cfg, {"bands.mmwave.tx_power_dbm": 31})) != config_hash(cfg)
    with pytest.raises(BadInputError, match="command line: key 'cell_size_m'"):
        with_overrides(cfg, {"cell_size_m": 0})


def test_schema_doc_in_sync():
    doc = (ROOT / "docs" / "scenario-schema.md").read_text()
    for row in markdown_table():
        assert row in doc, f"docs/scenario-schema.md lacks: {row}"
