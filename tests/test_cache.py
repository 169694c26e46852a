"""HDF5 city-map cache (spec 5): layout, round trip, reuse, staleness, damage, atomicity.

The cities here are tiny (200 m x 200 m, 20 x 20 cells, one site, 200 samples) so that the whole
module runs in seconds; the SIGKILL/SIGINT tests start a real ``uavtl build-city`` subprocess.
"""

from __future__ import annotations

import datetime as dt
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

import uavtl_cli
from tests.cli_helpers import URBAN_SITES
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
    remove_stale_temporaries,
    write_city_map,
)


def _mission_fit(area: float) -> dict:
    """A mission goal inside the area, where the schema has one (its default lies at 700-800 m)."""
    return (
        {"mission.goal_m": [0.7 * area, 0.8 * area]}
        if "goal_m" in SCHEMA.get("mission", {})
        else {}
    )


SMALL = {
    "area_m": 200.0,
    "map.samples": 200,
    "sites.positions_m": [[100.0, 100.0]],
    **_mission_fit(200.0),
}
SPEC_ROOT_ATTRS = (
    "format",
    "format_version",
    "uavtl_version",
    "config_sha256",
    "scenario_yaml",
    "env",
    "seed",
    "created_utc",
)
SPEC_GRID_ATTRS = ("cell_size_m", "nx", "ny", "altitude_m", "area_m")
SPEC_BAND_ATTRS = (
    "frequency_hz",
    "bandwidth_hz",
    "tx_power_dbm",
    "noise_dbm",
    "sinr_threshold_db",
    "outage_threshold",
    "samples",
    "path_loss",
    "fading",
    "array",
    "tilt_deg",
    "association",
)
ARRAYS = ("outage_probability", "failure", "mean_sinr_db", "los", "samples_used")


def scenario_yaml(name: str, area: float, samples: int, adaptive: bool = True, sites=None) -> str:
    """A scenario file for the CLI subprocesses (keys as in scenarios/urban.yaml)."""
    data = {
        "name": name,
        "description": "test city",
        "seed": 0,
        "area_m": area,
        "altitude_m": 100,
        "cell_size_m": 10,
        "city": {"alpha": 0.3, "beta": 500, "gamma_m": 15, "height_cap_m": 90},
        "sites": {"height_m": 25, "positions_m": sites or [[area / 2, area / 2]]},
        "map": {"samples": samples, "adaptive": adaptive},
    }
    for dotted, value in _mission_fit(area).items():
        section, key = dotted.split(".")
        data.setdefault(section, {})[key] = value
    return yaml.safe_dump(data, sort_keys=False)


SMALL_YAML = scenario_yaml("small", 200, 200)  # the same map config as SMALL
# The shipped urban layout (7 sites), J = 2000 without adaptive stopping: about 15 s on 2 cores
# (a few on a big machine) in ~20 kernel calls of under a second each, so a SIGINT is answered
# quickly. Always killed long before it finishes.
SLOW_YAML = scenario_yaml("slow", 1000, 2000, adaptive=False, sites=URBAN_SITES)


# ----------------------------------------------------------------------------- fixtures / helpers


@pytest.fixture(scope="module")
def small_cfg() -> dict:
    # Independent of the shipped urban.yaml (whose deployment is tuned per spec 8).
    return with_overrides(resolve(yaml.safe_load(SMALL_YAML), "small.yaml"), {"name": "urban"})


@pytest.fixture(scope="module")
def small_city(small_cfg):
    """Both bands of the small city, built once per module (do not mutate)."""
    return build_city_map(small_cfg, BANDS)


@pytest.fixture
def map_file(tmp_path, small_city) -> Path:
    return write_city_map(small_city, tmp_path / "maps" / "city.h5")


def _temporaries(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if ".tmp-" in p.name)


def _assert_same_maps(a, b) -> None:
    np.testing.assert_array_equal(a.buildings, b.buildings)
    np.testing.assert_array_equal(a.base_stations, b.base_stations)
    np.testing.assert_array_equal(a.no_fly, b.no_fly)
    assert sorted(a.bands) == sorted(b.bands)
    for name in a.bands:
        for ds in ARRAYS:
            x, y = getattr(a.bands[name], ds), getattr(b.bands[name], ds)
            assert x.dtype == y.dtype, (name, ds)
            np.testing.assert_array_equal(x, y, err_msg=f"{name}/{ds}")


def _env(tmp_path: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "UAVTL_DEBUG"}
    env.update(UAVTL_WORKDIR=str(tmp_path / "work"), UAVTL_NO_PROGRESS="1", COLUMNS="200")
    return env


def _wait_for(predicate, timeout: float, proc: subprocess.Popen | None = None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return bool(predicate())
        time.sleep(0.01)
    return False


# ----------------------------------------------------------------------------- layout, round trip


def test_round_trip_identical(map_file, small_city, small_cfg):
    back = read_city_map(map_file, small_cfg, bands=list(BANDS))
    assert back.cfg == small_cfg
    assert back.config_sha256 == small_city.config_sha256 == config_hash(small_cfg)
    _assert_same_maps(back, small_city)
    for name in BANDS:
        assert back.bands[name].attrs == small_city.bands[name].attrs
        assert back.bands[name].build_s == pytest.approx(small_city.bands[name].build_s)
    # without cfg/bands the file is read as it is
    again = read_city_map(map_file)
    _assert_same_maps(again, small_city)


def test_file_layout_with_raw_h5py(map_file, small_city, small_cfg):
    """Read the file as a user would (spec 5 is a public contract)."""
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
    _assert_same_maps(city, small_city)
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
    _assert_same_maps(city, small_city)  # the build is deterministic
    _assert_same_maps(read_city_map(map_file, small_cfg), small_city)
    assert _temporaries(map_file.parent) == []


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
    _assert_same_maps(stored, small_city)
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
    _assert_same_maps(city, small_city)
    _assert_same_maps(read_city_map(map_file, small_cfg), small_city)
    assert _temporaries(map_file.parent) == []


def test_corrupt_scenario_yaml_is_a_cache_error(map_file, small_cfg):
    _set_attr("scenario_yaml", "name: [unclosed")(map_file, small_cfg)
    with pytest.raises(CacheError):
        read_city_map(map_file)
    assert ensure_city_map(small_cfg, map_file, list(BANDS))[1].startswith("rebuilt (")


def test_missing_file_is_a_cache_error(tmp_path):
    with pytest.raises(CacheError, match="no such map file"):
        read_city_map(tmp_path / "absent.h5")


# ----------------------------------------------------------------------------- atomicity


class _Boom(KeyboardInterrupt):
    pass


@pytest.mark.parametrize("target", ["create_group", "create_dataset", "replace"])
def test_failed_write_keeps_old_file(target, map_file, small_cfg, monkeypatch):
    """A write that fails midway (after the temporary exists) leaves the old file untouched."""
    old = map_file.read_bytes()
    folder = map_file.parent
    seen_tmp: list[list[Path]] = []
    cfg2 = with_overrides(small_cfg, {"map.samples": 100})
    new_city = build_city_map(cfg2, BANDS)

    if target == "replace":

        def boom(*args, **kwargs):
            seen_tmp.append(_temporaries(folder))
            raise OSError(28, "No space left on device")

        monkeypatch.setattr(os, "replace", boom)
        expected = OSError
    else:
        original = getattr(h5py.Group, target)
        calls = [0]

        def boom(self, *args, **kwargs):
            calls[0] += 1
            if calls[0] == 2:  # one group/dataset written, then "Ctrl-C"
                seen_tmp.append(_temporaries(folder))
                raise _Boom()
            return original(self, *args, **kwargs)

        monkeypatch.setattr(h5py.Group, target, boom)
        expected = _Boom

    with pytest.raises(expected):
        write_city_map(new_city, map_file)
    monkeypatch.undo()
    assert seen_tmp and len(seen_tmp[0]) == 1, "the failure did not happen mid-write"
    assert seen_tmp[0][0].name.startswith(f".{map_file.name}.tmp-")
    assert map_file.read_bytes() == old
    assert _temporaries(folder) == []
    assert read_city_map(map_file, small_cfg).config_sha256 == config_hash(small_cfg)


def test_failed_first_write_leaves_nothing(tmp_path, small_city, monkeypatch):
    path = tmp_path / "fresh.h5"
    original = h5py.Group.create_dataset

    def boom(self, name, *args, **kwargs):
        if "mmwave" in self.name:
            raise _Boom()
        return original(self, name, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", boom)
    with pytest.raises(_Boom):
        write_city_map(small_city, path)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_folder_is_cache_error(tmp_path, small_city):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(CacheError):
        write_city_map(small_city, blocker / "city.h5")


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_remove_stale_temporaries(tmp_path):
    path = tmp_path / "city.h5"
    path.write_bytes(b"final")
    dead = _dead_pid()
    sleeper = subprocess.Popen(["sleep", "30"])
    try:
        stale = tmp_path / f".city.h5.tmp-{dead}"
        alive = tmp_path / f".city.h5.tmp-{sleeper.pid}"
        mine = tmp_path / f".city.h5.tmp-{os.getpid()}"
        odd = tmp_path / ".city.h5.tmp-notapid"
        other_map = tmp_path / f".other.h5.tmp-{dead}"
        for p in (stale, alive, mine, odd, other_map):
            p.write_bytes(b"partial")
        remove_stale_temporaries(path)
        assert not stale.exists()
        assert alive.exists() and mine.exists() and odd.exists() and other_map.exists()
        assert path.read_bytes() == b"final"
        remove_stale_temporaries(tmp_path / "nofolder" / "city.h5")  # no error
    finally:
        sleeper.kill()
        sleeper.wait()


def test_ensure_removes_stale_temporaries(map_file, small_cfg):
    stale = map_file.parent / f".{map_file.name}.tmp-{_dead_pid()}"
    stale.write_bytes(b"partial")
    assert ensure_city_map(small_cfg, map_file, list(BANDS))[1] == "reused"
    assert not stale.exists()


# ----------------------------------------------------------------------------- real interruptions

# Runs `uavtl build-city ...` in a subprocess with an optional hook: "slow-write" slows every HDF5
# dataset write so that a signal can land while the temporary file is half written (a small city
# writes in milliseconds); "mark-kernel" touches a marker file when a Monte Carlo kernel call
# starts.
HOOKED_CLI = textwrap.dedent("""\
    import os, pathlib, sys, time
    hook = os.environ.get("UAVTL_TEST_HOOK", "")
    marker = pathlib.Path(os.environ.get("UAVTL_TEST_MARKER", os.devnull))
    if hook == "slow-write":
        import h5py
        _create = h5py.Group.create_dataset
        def _slow(self, *args, **kwargs):
            time.sleep(0.15)
            return _create(self, *args, **kwargs)
        h5py.Group.create_dataset = _slow
    elif hook == "mark-kernel":  # from the 2nd call on: the kernel is compiled by then
        import uavtl_cli.maps.kernel as kernel
        _kernel, _calls = kernel.outage_kernel, []
        def _marked(*args, **kwargs):
            if _calls:
                marker.touch()
            _calls.append(1)
            return _kernel(*args, **kwargs)
        kernel.outage_kernel = _marked
    from uavtl_cli.cli.main import main
    sys.argv = ["uavtl", *sys.argv[1:]]
    main()
    """)


@pytest.fixture
def existing(tmp_path, small_city):
    """A valid map at the output path, and its bytes."""
    out = tmp_path / "out" / "city.h5"
    write_city_map(small_city, out)
    return out, out.read_bytes()


def _start(tmp_path: Path, scenario: str, out: Path, hook: str | None = None) -> subprocess.Popen:
    yml = tmp_path / "scenario.yaml"
    yml.write_text(scenario)
    env = _env(tmp_path)
    if hook:
        script = tmp_path / "hooked_cli.py"
        script.write_text(HOOKED_CLI)
        head = [sys.executable, str(script)]
        env.update(UAVTL_TEST_HOOK=hook, UAVTL_TEST_MARKER=str(tmp_path / "marker"))
    else:
        head = [sys.executable, "-m", "uavtl_cli"]
    cmd = [*head, "build-city", "--scenario", str(yml), "--out", str(out), "--force", "--quiet"]
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path
    )


def _signal_and_wait(proc: subprocess.Popen, sig: int, ready, timeout: float) -> str:
    """Wait until ``ready()`` (or ``timeout``), send ``sig`` to the live build, return stderr."""
    try:
        _wait_for(ready, timeout, proc)
        assert proc.poll() is None, "the build finished before the signal; enlarge the city"
        proc.send_signal(sig)
        return proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _check_old_file(out: Path, old: bytes, small_cfg) -> None:
    assert out.read_bytes() == old
    assert read_city_map(out, small_cfg).config_sha256 == config_hash(small_cfg)


def test_sigkill_during_build_keeps_old_file(tmp_path, existing, small_cfg):
    """A real `uavtl build-city --force` of a slow city, killed after ~1.5 s."""
    out, old = existing
    proc = _start(tmp_path, SLOW_YAML, out)
    _signal_and_wait(proc, signal.SIGKILL, lambda: bool(_temporaries(out.parent)), 1.5)
    assert proc.returncode == -signal.SIGKILL
    _check_old_file(out, old, small_cfg)
    remove_stale_temporaries(out)
    assert _temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


def test_sigkill_during_write_keeps_old_file(tmp_path, existing, small_cfg):
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="slow-write")

    def half_written() -> bool:
        return bool(_temporaries(out.parent)) and time.sleep(0.4) is None

    _signal_and_wait(proc, signal.SIGKILL, half_written, 60)
    assert proc.returncode == -signal.SIGKILL
    _check_old_file(out, old, small_cfg)
    # the killed build's temporary is left behind; its pid is gone, so it is stale
    assert [p.name for p in _temporaries(out.parent)] == [f".{out.name}.tmp-{proc.pid}"]
    remove_stale_temporaries(out)
    assert _temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


def test_sigint_during_write_is_one_line_error(tmp_path, existing, small_cfg):
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="slow-write")

    def half_written() -> bool:
        return bool(_temporaries(out.parent)) and time.sleep(0.4) is None

    stderr = _signal_and_wait(proc, signal.SIGINT, half_written, 60)
    assert proc.returncode == 130
    # click prints an empty line to stderr before its Abort (see test_cli.py); ignore it here
    assert [ln for ln in stderr.splitlines() if ln.strip()] == ["error: interrupted"], stderr
    assert "Traceback" not in stderr
    assert _temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


def test_sigint_during_build_keeps_old_file(tmp_path, existing, small_cfg):
    """A real `uavtl build-city --force`, SIGINT after ~1.5 s: however the process ends, the old
    file is intact and no temporary remains (the exact message is checked below)."""
    out, old = existing
    proc = _start(tmp_path, SLOW_YAML, out)
    stderr = _signal_and_wait(proc, signal.SIGINT, lambda: bool(_temporaries(out.parent)), 1.5)
    assert proc.returncode != 0
    assert "Traceback" not in stderr
    assert _temporaries(out.parent) == []
    _check_old_file(out, old, small_cfg)


def test_sigint_during_kernel_is_one_line_error(tmp_path, existing, small_cfg):
    out, old = existing
    marker = tmp_path / "marker"
    proc = _start(tmp_path, SLOW_YAML, out, hook="mark-kernel")

    def in_kernel() -> bool:
        return marker.exists() and time.sleep(0.3) is None

    stderr = _signal_and_wait(proc, signal.SIGINT, in_kernel, 60)
    _check_old_file(out, old, small_cfg)
    assert _temporaries(out.parent) == []
    lines = [ln for ln in stderr.splitlines() if ln.strip()]  # the blank line: see test_cli.py
    assert (proc.returncode, lines) == (130, ["error: interrupted"]), stderr


def test_killed_build_then_normal_build_succeeds(tmp_path, existing, small_cfg):
    """After a SIGKILL mid-write, the next build removes the stale temporary and reuses the file."""
    out, old = existing
    proc = _start(tmp_path, SMALL_YAML, out, hook="slow-write")
    _signal_and_wait(proc, signal.SIGKILL, lambda: bool(_temporaries(out.parent)), 60)
    assert len(_temporaries(out.parent)) == 1
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "uavtl_cli",
            "build-city",
            "--scenario",
            str(tmp_path / "scenario.yaml"),
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        env=_env(tmp_path),
        cwd=tmp_path,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    # SMALL_YAML has the map config of small_cfg (only name/description differ): the old file,
    # untouched by the killed build, is reused and the dead build's temporary is removed.
    assert "reused" in res.stdout, res.stdout
    assert _temporaries(out.parent) == []
    assert out.read_bytes() == old
    read_city_map(out, load_scenario(path=tmp_path / "scenario.yaml"), bands=list(BANDS))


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
