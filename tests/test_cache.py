"""HDF5 city-map cache (docs/model.md, section 5): layout, round trip, reuse, staleness, damage.

Atomic writes and real SIGKILL/SIGINT interruptions of ``uavtl build-city`` are in
test_cache_interrupts.py; the tiny city and the helpers are in cache_helpers.py, its fixtures
in conftest.py.
"""

from __future__ import annotations

import datetime as dt
import shutil
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

import uavtl_cli
from tests.cache_helpers import (
    SMALL,
    SMALL_YAML,
    SPEC_BAND_ATTRS,
    SPEC_GRID_ATTRS,
    SPEC_ROOT_ATTRS,
    assert_same_maps,
    temporaries,
)
from uavtl_cli.config.scenario import config_hash, load_scenario, resolve, with_overrides
from uavtl_cli.config.schema import SCHEMA
from uavtl_cli.errors import BadInputError, CacheError, UavtlError
from uavtl_cli.maps.builder import BANDS, band_attrs, build_city_map
from uavtl_cli.maps.cache import (
    FORMAT,
    FORMAT_VERSION,
    default_map_path,
    ensure_city_map,
    read_city_map,
    write_city_map,
)

# ----------------------------------------------------------------------------- layout, round trip


def test_round_trip_identical(map_file, small_city, small_cfg):
    back = read_city_map(map_file, small_cfg, bands=list(BANDS))
    assert back.cfg == small_cfg
    assert back.config_sha256 == small_city.config_sha256 == config_hash(small_cfg)
    assert_same_maps(back, small_city)
    for name in BANDS:
        assert back.bands[name].attrs == small_city.bands[name].attrs
        assert back.bands[name].build_s == pytest.approx(small_city.bands[name].build_s)
    # without cfg/bands the file is read as it is
    again = read_city_map(map_file)
    assert_same_maps(again, small_city)


def test_file_layout_with_raw_h5py(map_file, small_city, small_cfg):
    """Read the file as a user would (docs/model.md, section 5: a public contract)."""
    ny = nx = 20
    n_sites = 1
    before = dt.datetime.now(dt.timezone.utc) - dt.timedelta(minutes=5)
    with h5py.File(map_file, "r") as f:
        a = f.attrs
        assert set(SPEC_ROOT_ATTRS) <= set(a.keys())
        assert a["format"] == FORMAT == "uavtl-citymap"
        assert isinstance(a["format_version"], np.integer | int)
        assert int(a["format_version"]) == FORMAT_VERSION
        assert a["uavtl_version"] == uavtl_cli.__version__
        assert a["config_sha256"] == config_hash(small_cfg)
        assert len(a["config_sha256"]) == 64 and int(a["config_sha256"], 16) >= 0
        assert yaml.safe_load(a["scenario_yaml"]) == small_cfg
        assert config_hash(yaml.safe_load(a["scenario_yaml"])) == a["config_sha256"]
        assert a["env"] == small_cfg["name"] == "urban"
        assert int(a["seed"]) == small_cfg["seed"]
        created = dt.datetime.fromisoformat(str(a["created_utc"]))
        assert created.utcoffset() == dt.timedelta(0)
        assert before <= created <= dt.datetime.now(dt.timezone.utc) + dt.timedelta(minutes=5)

        b = f["city/buildings"]
        assert b.dtype == np.float64 and b.ndim == 2 and b.shape[1] == 5
        assert b.shape[0] == len(small_city.buildings) > 0
        np.testing.assert_array_equal(b[()], small_city.buildings)
        assert np.all(b[:, 2] > b[:, 0]) and np.all(b[:, 3] > b[:, 1]) and np.all(b[:, 4] > 0)
        s = f["city/base_stations"]
        assert s.dtype == np.float64 and s.shape == (n_sites, 3)
        np.testing.assert_array_equal(s[()], small_city.base_stations)
        np.testing.assert_array_equal(s.attrs["sector_azimuths_deg"], [30.0, 150.0, 270.0])
        assert f["city/no_fly"].dtype == np.uint8 and f["city/no_fly"].shape == (ny, nx)

        g = f["grid"].attrs
        assert set(SPEC_GRID_ATTRS) <= set(g.keys())
        assert float(g["cell_size_m"]) == 10.0
        assert (int(g["nx"]), int(g["ny"])) == (nx, ny)
        assert float(g["altitude_m"]) == 100.0
        assert float(g["area_m"]) == 200.0

        assert sorted(f["bands"].keys()) == sorted(BANDS)
        expected = {
            "outage_probability": (np.float32, (ny, nx)),
            "failure": (np.uint8, (ny, nx)),
            "mean_sinr_db": (np.float32, (ny, nx)),
            "los": (np.uint8, (n_sites, ny, nx)),
        }
        for name in BANDS:
            grp = f[f"bands/{name}"]
            for ds, (dtype, shape) in expected.items():
                assert grp[ds].dtype == np.dtype(dtype), (name, ds)
                assert grp[ds].shape == shape, (name, ds)
            p = grp["outage_probability"][()]
            assert np.all((p >= 0) & (p <= 1))
            np.testing.assert_array_equal(
                grp["failure"][()], (p >= np.float32(0.9)).astype(np.uint8)
            )
            assert set(np.unique(grp["los"][()])) <= {0, 1}
            attrs = dict(grp.attrs)
            assert set(SPEC_BAND_ATTRS) <= set(attrs), set(SPEC_BAND_ATTRS) - set(attrs)
            want = band_attrs(small_cfg, name)
            for key in SPEC_BAND_ATTRS:
                got = attrs[key]
                got = got.decode() if isinstance(got, bytes) else got
                assert got == want[key], (name, key, got, want[key])
            assert attrs["samples"] == 200 and attrs["outage_threshold"] == 0.9
        sub6, mm = f["bands/sub6"].attrs, f["bands/mmwave"].attrs
        assert sub6["frequency_hz"] == 2e9 and mm["frequency_hz"] == 28e9
        assert sub6["bandwidth_hz"] == 10e6 and mm["bandwidth_hz"] == 100e6
        assert sub6["tx_power_dbm"] == small_cfg["bands"]["sub6"]["tx_power_dbm"] == 36.0
        assert mm["tx_power_dbm"] == small_cfg["bands"]["mmwave"]["tx_power_dbm"]
        assert sub6["noise_dbm"] == pytest.approx(-104.0) and mm["noise_dbm"] == -90.0
        assert sub6["tilt_deg"] == 10.0 and mm["tilt_deg"] == -10.0
        assert sub6["path_loss"] == "uma_av" and mm["path_loss"] == "power_law"

        def has_checksum(name, obj):
            if isinstance(obj, h5py.Dataset):
                assert obj.fletcher32, f"{name} has no Fletcher-32 checksum"

        f.visititems(has_checksum)


def test_default_map_path(tmp_path, small_cfg):
    assert default_map_path(tmp_path, small_cfg) == tmp_path / "cities" / "urban-seed0.h5"
    other = with_overrides(small_cfg, {"seed": 7, "name": "x"})
    assert default_map_path(tmp_path, other) == tmp_path / "cities" / "x-seed7.h5"


# ----------------------------------------------------------------------------- reuse and staleness


def test_reuse_does_not_rewrite(map_file, small_city, small_cfg):
    before = map_file.stat()
    data = map_file.read_bytes()
    time.sleep(0.02)
    city, status = ensure_city_map(small_cfg, map_file, ["sub6", "mmwave"])
    assert status == "reused"
    assert_same_maps(city, small_city)
    after = map_file.stat()
    assert (after.st_ino, after.st_mtime_ns, after.st_size) == (
        before.st_ino,
        before.st_mtime_ns,
        before.st_size,
    )
    assert map_file.read_bytes() == data
    # a subset of the stored bands is reused too
    assert ensure_city_map(small_cfg, map_file, ["mmwave"])[1] == "reused"


def test_force_rebuilds(map_file, small_city, small_cfg):
    ino = map_file.stat().st_ino
    city, status = ensure_city_map(small_cfg, map_file, list(BANDS), force=True)
    assert status == "rebuilt (forced)"
    assert map_file.stat().st_ino != ino  # a new file moved into place
    assert_same_maps(city, small_city)  # the build is deterministic
    assert_same_maps(read_city_map(map_file, small_cfg), small_city)
    assert temporaries(map_file.parent) == []


def test_fresh_path_is_built(tmp_path, small_cfg, small_city):
    path = tmp_path / "new" / "sub" / "city.h5"
    city, status = ensure_city_map(small_cfg, path, ["sub6"])
    assert status == "built"
    assert list(city.bands) == ["sub6"]
    assert read_city_map(path, small_cfg, ["sub6"]).bands["sub6"].failure.shape == (20, 20)
    np.testing.assert_array_equal(
        city.bands["sub6"].outage_probability, small_city.bands["sub6"].outage_probability
    )


@pytest.mark.parametrize(
    "key, value",
    [
        ("map.samples", 300),
        ("bands.sub6.tx_power_dbm", 30.0),
        ("seed", 1),
    ],
)
def test_stale_config_is_rebuilt(map_file, small_cfg, key, value):
    cfg2 = with_overrides(small_cfg, {key: value})
    assert config_hash(cfg2) != config_hash(small_cfg)
    with pytest.raises(CacheError, match="other settings"):
        read_city_map(map_file, cfg2)
    city, status = ensure_city_map(cfg2, map_file, list(BANDS))
    assert status.startswith("rebuilt (") and "other settings" in status, status
    assert city.config_sha256 == config_hash(cfg2)
    assert read_city_map(map_file, cfg2).config_sha256 == config_hash(cfg2)
    with pytest.raises(CacheError):
        read_city_map(map_file, small_cfg)
    assert ensure_city_map(cfg2, map_file, list(BANDS))[1] == "reused"


@pytest.mark.parametrize(
    "key, value",
    [
        ("description", "a different description"),
        ("name", "renamed"),
        # sections added for the simulator, outside the map sections (when the schema has them)
        *[
            (f"{sec}.{key}", val)
            for sec, key, val in (("mission", "max_steps", 57), ("evaluation", "episodes", 33))
            if key in SCHEMA.get(sec, {})
        ],
    ],
)
def test_hash_ignores_non_map_keys(small_cfg, map_file, key, value):
    cfg2 = with_overrides(small_cfg, {key: value})
    node = cfg2
    for part in key.split("."):
        node = node[part]
    assert node == value
    assert config_hash(cfg2) == config_hash(small_cfg)
    city, what = ensure_city_map(cfg2, map_file, list(BANDS))
    # reused, and the caller's settings outside the map sections apply, not the builder's
    assert what == "reused" and city.cfg == cfg2


def test_reused_map_takes_the_callers_failure_budget(small_cfg, map_file):
    """A d_th sweep reuses one map file: each run's world must see its own budget."""
    from uavtl_cli.sim.world import world_from_city

    ensure_city_map(small_cfg, map_file, list(BANDS))
    for budget in (0, 3, 10):
        cfg = with_overrides(small_cfg, {"mission.failure_budget": budget})
        city, what = ensure_city_map(cfg, map_file, list(BANDS))
        assert what == "reused"
        assert world_from_city(city, "sub6").failure_budget == budget


@pytest.mark.parametrize(
    "key, value",
    [
        ("area_m", 300.0),
        ("altitude_m", 120.0),
        ("cell_size_m", 20.0),
        ("city.alpha", 0.2),
        ("city.jitter", True),
        ("sites.height_m", 30.0),
        ("sites.positions_m", [[50.0, 50.0]]),
        ("sites.sector_azimuths_deg", [0.0, 120.0, 240.0]),
        ("bands.mmwave.noise_dbm", -95.0),
        ("bands.sub6.fading.los.k_db", 10.0),
        ("map.association", "min_outage"),
        ("map.noise", False),
        ("map.adaptive", False),
        ("map.outage_threshold", 0.8),
    ],
)
def test_hash_covers_map_keys(small_cfg, key, value):
    assert config_hash(with_overrides(small_cfg, {key: value})) != config_hash(small_cfg)


def test_hash_is_canonical(small_cfg):
    """Ints and floats from YAML resolve the same; key order does not matter."""
    from_yaml_like = with_overrides(
        resolve(yaml.safe_load(SMALL_YAML), "x"),
        {**SMALL, "area_m": 200, "sites.positions_m": [[100, 100]]},
    )
    assert config_hash(from_yaml_like) == config_hash(small_cfg)
    reordered = dict(reversed(list(small_cfg.items())))
    assert config_hash(reordered) == config_hash(small_cfg)


def test_missing_band_rebuilt_with_union(tmp_path, small_cfg, small_city):
    path = write_city_map(build_city_map(small_cfg, ["sub6"]), tmp_path / "one.h5")
    with pytest.raises(CacheError, match="mmwave"):
        read_city_map(path, small_cfg, bands=["mmwave"])
    city, status = ensure_city_map(small_cfg, path, ["mmwave"])
    assert status == "rebuilt (band(s) mmwave missing)"
    assert sorted(city.bands) == sorted(BANDS)
    stored = read_city_map(path, small_cfg, bands=list(BANDS))
    assert sorted(stored.bands) == sorted(BANDS)
    assert_same_maps(stored, small_city)
    assert ensure_city_map(small_cfg, path, ["sub6"])[1] == "reused"


# ----------------------------------------------------------------------------- damage detection


def _truncate(path: Path, _cfg) -> None:
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(size // 2)


def _flip_chunk(dataset: str):
    def damage(path: Path, _cfg) -> None:
        with h5py.File(path, "r") as f:
            info = f[dataset].id.get_chunk_info(0)
        assert info.size >= 8
        data = bytearray(path.read_bytes())
        mid = info.byte_offset + info.size // 2
        for i in range(-2, 2):
            data[mid + i] ^= 0xFF
        path.write_bytes(bytes(data))

    return damage


def _other_format(path: Path, _cfg) -> None:
    path.unlink()
    with h5py.File(path, "w") as f:
        f.create_dataset("data", data=np.arange(10))


def _not_hdf5(path: Path, _cfg) -> None:
    path.write_text("this is not an HDF5 file\n")


def _set_attr(name, value):
    def damage(path: Path, _cfg) -> None:
        with h5py.File(path, "a") as f:
            f.attrs[name] = value

    return damage


def _other_settings(path: Path, cfg) -> None:
    cfg2 = with_overrides(cfg, {"map.samples": 100})
    write_city_map(build_city_map(cfg2, BANDS), path)


def _wrong_dtype(path: Path, _cfg) -> None:
    with h5py.File(path, "a") as f:
        p = f["bands/sub6/outage_probability"][()]
        del f["bands/sub6/outage_probability"]
        f.create_dataset("bands/sub6/outage_probability", data=p.astype(np.float64))


def _wrong_shape(path: Path, _cfg) -> None:
    with h5py.File(path, "a") as f:
        del f["bands/mmwave/failure"]
        f.create_dataset("bands/mmwave/failure", data=np.zeros((10, 20), np.uint8))


def _missing_dataset(path: Path, _cfg) -> None:
    with h5py.File(path, "a") as f:
        del f["city/buildings"]


DAMAGE = {
    "truncated": _truncate,
    "flipped-outage": _flip_chunk("bands/sub6/outage_probability"),
    "flipped-sinr": _flip_chunk("bands/mmwave/mean_sinr_db"),
    "flipped-buildings": _flip_chunk("city/buildings"),
    "other-format": _other_format,
    "not-hdf5": _not_hdf5,
    "format-name": _set_attr("format", "something-else"),
    "format-version": _set_attr("format_version", FORMAT_VERSION + 1),
    "stored-hash": _set_attr("config_sha256", "0" * 64),
    "other-settings": _other_settings,
    "wrong-dtype": _wrong_dtype,
    "wrong-shape": _wrong_shape,
    "missing-dataset": _missing_dataset,
}


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_damaged_file_detected_and_rebuilt(kind, map_file, small_cfg, small_city):
    DAMAGE[kind](map_file, small_cfg)
    with pytest.raises(CacheError) as info:
        read_city_map(map_file, small_cfg)
    err = info.value
    assert isinstance(err, BadInputError) and isinstance(err, UavtlError)
    assert err.exit_code == 2
    assert str(map_file) in str(err) and "\n" not in str(err)
    if kind != "other-settings":  # that file is valid on its own, just not for small_cfg
        with pytest.raises(CacheError):
            read_city_map(map_file)

    city, status = ensure_city_map(small_cfg, map_file, list(BANDS))
    assert status.startswith("rebuilt ("), status
    assert_same_maps(city, small_city)
    assert_same_maps(read_city_map(map_file, small_cfg), small_city)
    assert temporaries(map_file.parent) == []


def test_corrupt_scenario_yaml_is_a_cache_error(map_file, small_cfg):
    _set_attr("scenario_yaml", "name: [unclosed")(map_file, small_cfg)
    with pytest.raises(CacheError):
        read_city_map(map_file)
    assert ensure_city_map(small_cfg, map_file, list(BANDS))[1].startswith("rebuilt (")


def test_missing_file_is_a_cache_error(tmp_path):
    with pytest.raises(CacheError, match="no such map file"):
        read_city_map(tmp_path / "absent.h5")


def test_yaml_scenario_matches_small_cfg(tmp_path, small_cfg):
    """SMALL_YAML resolves to the same map config as SMALL, up to name/description."""
    yml = tmp_path / "s.yaml"
    yml.write_text(SMALL_YAML)
    cfg = load_scenario(path=yml)
    assert cfg["name"] == "small"
    assert config_hash(cfg) == config_hash(small_cfg)


def test_shutil_copy_of_map_is_reused(map_file, small_cfg, tmp_path):
    """The file is self-contained: a copy elsewhere is valid and reused."""
    copy = tmp_path / "elsewhere" / "copy.h5"
    copy.parent.mkdir()
    shutil.copy(map_file, copy)
    assert ensure_city_map(small_cfg, copy, list(BANDS))[1] == "reused"
