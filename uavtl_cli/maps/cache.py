"""HDF5 city-map files (layout: docs/cache-format.md).

Files are written to a temporary file in the target folder and moved into place with
``os.replace``, so an interrupted build never leaves a partial file at the final path. Every read
checks the format, version, config hash, shapes and dtypes; datasets carry Fletcher-32 checksums
so a damaged chunk fails loudly instead of returning wrong numbers.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from uavtl_cli import __version__
from uavtl_cli.config.scenario import config_hash, to_yaml
from uavtl_cli.errors import CacheError
from uavtl_cli.maps.builder import BandMap, CityMap, grid_shape
from uavtl_cli.signals import raise_if_interrupted

FORMAT = "uavtl-citymap"
FORMAT_VERSION = 1
_BAND_DATASETS = {
    "outage_probability": np.float32,
    "failure": np.uint8,
    "mean_sinr_db": np.float32,
    "los": np.uint8,
    "samples_used": np.int32,
}


def _tmp_prefix(path: Path) -> str:
    return f".{path.name}.tmp-"


def remove_stale_temporaries(path: Path) -> None:
    """Delete temporaries left by builds that were killed (their process no longer exists)."""
    folder = path.parent
    if not folder.is_dir():
        return
    for tmp in folder.glob(_tmp_prefix(path) + "*"):
        try:
            pid = int(tmp.name.rsplit("-", 1)[1])
        except ValueError:
            continue
        if pid != os.getpid() and not _pid_alive(pid):
            tmp.unlink(missing_ok=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def write_city_map(city: CityMap, path: str | Path) -> Path:
    """Write atomically; the old file at ``path`` stays intact until the new one is complete."""
    import h5py

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CacheError(f"cannot create folder {path.parent} ({exc.strerror})") from None
    if not os.access(path.parent, os.W_OK):
        raise CacheError(f"output folder {path.parent} is not writable")
    tmp = path.parent / f"{_tmp_prefix(path)}{os.getpid()}"
    opts = {"compression": "gzip", "compression_opts": 4, "shuffle": True, "fletcher32": True}
    try:
        handle = h5py.File(tmp, "w")
    except OSError as exc:
        raise CacheError(f"cannot write {path} ({_short(exc)})") from None
    try:
        with handle as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["uavtl_version"] = __version__
            f.attrs["config_sha256"] = city.config_sha256
            f.attrs["scenario_yaml"] = to_yaml(city.cfg)
            f.attrs["env"] = city.cfg["name"]
            f.attrs["seed"] = city.cfg["seed"]
            f.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(
                timespec="seconds"
            )
            f.attrs["bands"] = ",".join(city.bands)
            g = f.create_group("city")
            g.create_dataset("buildings", data=city.buildings.astype(np.float64), **opts)
            bs = g.create_dataset(
                "base_stations", data=city.base_stations.astype(np.float64), **opts
            )
            bs.attrs["sector_azimuths_deg"] = np.asarray(
                city.cfg["sites"]["sector_azimuths_deg"], float
            )
            g.create_dataset("no_fly", data=city.no_fly.astype(np.uint8), **opts)
            grid = f.create_group("grid")
            grid.attrs["cell_size_m"] = float(city.cfg["cell_size_m"])
            grid.attrs["nx"] = city.nx
            grid.attrs["ny"] = city.ny
            grid.attrs["altitude_m"] = float(city.cfg["altitude_m"])
            grid.attrs["area_m"] = float(city.cfg["area_m"])
            for name, bm in city.bands.items():
                bg = f.create_group(f"bands/{name}")
                for ds, dtype in _BAND_DATASETS.items():
                    bg.create_dataset(ds, data=np.asarray(getattr(bm, ds), dtype=dtype), **opts)
                for key, value in bm.attrs.items():
                    bg.attrs[key] = value
                bg.attrs["build_s"] = float(bm.build_s)
            f.flush()
            os.fsync(f.id.get_vfd_handle())
        raise_if_interrupted()  # a Ctrl-C swallowed during the build keeps the old map
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_city_map(
    path: str | Path, cfg: dict | None = None, bands: Sequence[str] | None = None
) -> CityMap:
    """Read and validate a map file. With ``cfg`` the file must have been built from it (same
    config hash); ``bands`` must all be present. Any problem raises ``CacheError``."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise CacheError(f"{path}: no such map file")
    try:
        with h5py.File(path, "r") as f:
            return _read_open(f, path, cfg, bands)
    except CacheError:
        raise
    except (OSError, KeyError, ValueError, TypeError, yaml.YAMLError) as exc:
        raise CacheError(f"{path}: damaged or unreadable map file ({_short(exc)})") from None


def _short(exc: BaseException) -> str:
    return str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__


def _read_open(f, path: Path, cfg: dict | None, bands: Sequence[str] | None) -> CityMap:
    if f.attrs.get("format") != FORMAT:
        raise CacheError(f"{path}: not a uavtl city map (format {f.attrs.get('format')!r})")
    version = int(f.attrs.get("format_version", -1))
    if version != FORMAT_VERSION:
        raise CacheError(f"{path}: format version {version}, this uavtl reads {FORMAT_VERSION}")
    stored_cfg = yaml.safe_load(str(f.attrs["scenario_yaml"]))
    stored_hash = str(f.attrs["config_sha256"])
    if config_hash(stored_cfg) != stored_hash:
        raise CacheError(f"{path}: stored scenario does not match its config hash")
    if cfg is not None and config_hash(cfg) != stored_hash:
        raise CacheError(f"{path}: built for other settings (config hash {stored_hash[:12]})")
    ny, nx = grid_shape(stored_cfg)
    grid = f["grid"].attrs
    if (int(grid["ny"]), int(grid["nx"])) != (ny, nx):
        raise CacheError(f"{path}: grid attributes do not match the scenario")
    buildings = _dataset(f, "city/buildings", np.float64, path)
    sites = _dataset(f, "city/base_stations", np.float64, path)
    no_fly = _dataset(f, "city/no_fly", np.uint8, path)
    if buildings.ndim != 2 or buildings.shape[1] != 5 or sites.ndim != 2 or sites.shape[1] != 3:
        raise CacheError(f"{path}: city datasets have wrong shapes")
    if no_fly.shape != (ny, nx):
        raise CacheError(f"{path}: city/no_fly has shape {no_fly.shape}, expected {(ny, nx)}")
    present = [b for b in str(f.attrs.get("bands", "")).split(",") if b]
    if "bands" not in f or sorted(present) != sorted(f["bands"].keys()):
        raise CacheError(f"{path}: band list does not match the stored bands")
    wanted = list(bands) if bands is not None else present
    missing = [b for b in wanted if b not in present]
    if missing:
        raise CacheError(f"{path}: band(s) {', '.join(missing)} not in this file")
    # The hash covers only the map sections: the caller's mission and evaluation (d_th, say)
    # are its own, not those of whoever built the file.
    city = CityMap(stored_cfg if cfg is None else cfg, stored_hash, buildings, sites, no_fly)
    for name in wanted:
        g = f[f"bands/{name}"]
        arrays = {}
        for ds, dtype in _BAND_DATASETS.items():
            arr = _dataset(f, f"bands/{name}/{ds}", dtype, path)
            expected = (len(sites), ny, nx) if ds == "los" else (ny, nx)
            if arr.shape != expected:
                raise CacheError(
                    f"{path}: bands/{name}/{ds} has shape {arr.shape}, expected {expected}"
                )
            arrays[ds] = arr
        attrs = {k: _plain(v) for k, v in g.attrs.items()}
        city.bands[name] = BandMap(**arrays, attrs=attrs, build_s=float(attrs.pop("build_s", 0.0)))
    return city


def _dataset(f, name: str, dtype, path: Path) -> np.ndarray:
    if name not in f:
        raise CacheError(f"{path}: missing dataset {name}")
    ds = f[name]
    if ds.dtype != np.dtype(dtype):
        raise CacheError(f"{path}: {name} has dtype {ds.dtype}, expected {np.dtype(dtype)}")
    return ds[()]  # reading verifies the Fletcher-32 checksums


def _plain(value):
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def default_map_path(workdir: Path, cfg: dict) -> Path:
    """``<workdir>/cities/<env>-seed<seed>.h5``: one file per city, replaced when stale."""
    return workdir / "cities" / f"{cfg['name']}-seed{cfg['seed']}.h5"


def ensure_city_map(
    cfg: dict, path: str | Path, bands: Sequence[str], force: bool = False, progress=None
) -> tuple[CityMap, str]:
    """Reuse a valid file at ``path`` or (re)build it. Returns the map and what happened:
    ``"reused"``, ``"built"`` or ``"rebuilt (<reason>)"``."""
    from uavtl_cli.maps.builder import build_city_map

    path = Path(path)
    if path.is_dir():
        raise CacheError(f"{path}: is a folder, not a map file")
    remove_stale_temporaries(path)
    reason = "forced" if force else None
    if path.exists() and not force:
        try:
            existing = read_city_map(path, cfg)
        except CacheError as exc:
            reason = str(exc).split(": ", 1)[-1]
        else:
            missing = [b for b in bands if b not in existing.bands]
            if not missing:
                return existing, "reused"
            reason = f"band(s) {', '.join(missing)} missing"
            bands = list(dict.fromkeys([*existing.bands, *bands]))
    city = build_city_map(cfg, bands, progress=progress)
    write_city_map(city, path)
    return city, "built" if reason is None else f"rebuilt ({reason})"


def check_map_target(path: str | Path) -> None:
    """Refuse to build over a file that is not a uavtl map (text, another tool's HDF5, a run's
    config), even with ``--force``, which means "rebuild the map": a path the user named may
    hold anything, and what is not a map is theirs to delete. A damaged uavtl map, or any file
    at the cache's own path (``ensure_city_map``), is rebuilt as before."""
    import h5py

    path = Path(path)
    if not path.is_file():
        return
    keep = "delete it or choose another --out"
    if not h5py.is_hdf5(path):
        raise CacheError(f"{path}: exists and is not a uavtl map; {keep}")
    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
    except (OSError, KeyError, ValueError, TypeError):
        return  # a damaged HDF5 file: a damaged map, rebuilt
    if fmt != FORMAT:
        raise CacheError(f"{path}: an HDF5 file that is not a uavtl map; {keep}")


__all__ = [
    "check_map_target",
    "FORMAT",
    "FORMAT_VERSION",
    "default_map_path",
    "ensure_city_map",
    "read_city_map",
    "remove_stale_temporaries",
    "write_city_map",
]
