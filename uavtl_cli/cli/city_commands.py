"""``uavtl build-city`` and ``uavtl plot-city``."""

from __future__ import annotations

import functools
import time
from pathlib import Path

import click

from uavtl_cli.cli.common import (
    band_progress,
    check_png_target,
    check_writable,
    console,
    out_option,
    progress_bar,
    workdir_option,
)
from uavtl_cli.errors import BadInputError


def city_options(func):
    """Options that pick and override a scenario (shared by every command that needs a city)."""

    @click.option(
        "--env",
        default=None,
        metavar="NAME",
        help="Shipped scenario (suburban, urban, dense_urban, highrise, snarm_2km). "
        "[default: highrise]",
    )
    @click.option(
        "--scenario",
        "scenario_file",
        type=click.Path(dir_okay=False),
        default=None,
        help="Scenario YAML file (see docs/scenario-schema.md) instead of --env.",
    )
    @click.option("--seed", type=int, default=None, help="City seed (overrides the scenario).")
    @click.option("--samples", type=int, default=None, help="Fading samples J per cell.")
    @click.option("--cell-size", type=float, default=None, help="Grid cell side [m].")
    @workdir_option
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        return func(*args, **kwargs)

    return wrapper


def resolve_city_config(env, scenario_file, seed, samples, cell_size) -> dict:
    """The resolved scenario after command-line overrides (validated like the YAML)."""
    from uavtl_cli.config.scenario import load_scenario, with_overrides

    cfg = load_scenario(env, scenario_file)
    overrides = {
        k: v
        for k, v in (("seed", seed), ("map.samples", samples), ("cell_size_m", cell_size))
        if v is not None
    }
    return with_overrides(cfg, overrides) if overrides else cfg


def load_city(env, scenario_file, seed, samples, cell_size, workdir, map_file=None):
    """The city for a command: ``--map FILE`` (which must match the scenario when one is named),
    else the scenario's cached map, built first if missing or stale (both bands)."""
    from uavtl_cli.maps.builder import BANDS
    from uavtl_cli.maps.cache import default_map_path, ensure_city_map, read_city_map

    named = env is not None or scenario_file is not None or seed is not None or samples is not None
    if map_file:
        cfg = None
        if named or cell_size is not None:
            cfg = resolve_city_config(env, scenario_file, seed, samples, cell_size)
        return read_city_map(map_file, cfg)
    cfg = resolve_city_config(env, scenario_file, seed, samples, cell_size)
    path = default_map_path(workdir, cfg)
    check_writable(path)
    with progress_bar(False) as progress:
        city, _ = ensure_city_map(cfg, path, list(BANDS), progress=band_progress(progress))
    return city


def parse_bands(text: str) -> list[str]:
    from uavtl_cli.maps.builder import BANDS

    bands = [b.strip() for b in text.split(",") if b.strip()]
    unknown = [b for b in bands if b not in BANDS]
    if not bands or unknown:
        raise BadInputError(
            f"unknown band '{', '.join(unknown) or text}' (choose from {', '.join(BANDS)})"
        )
    return list(dict.fromkeys(bands))


def _summary_table(city, status: str, elapsed: float):
    from rich.table import Table

    from uavtl_cli.maps.summary import band_summary

    rows = band_summary(city)
    table = Table(
        title=f"{city.cfg['name']} (seed {city.cfg['seed']}): {status} in {elapsed:.2f} s"
    )
    for col in (
        "band",
        "failure share",
        "mean SINR [dB]",
        "LoS share",
        "sub6/mmwave differ",
        "mean samples",
        "build [s]",
    ):
        table.add_column(col, justify="right" if col != "band" else "left")
    for r in rows:
        differ = "-" if r["failure_differs_share"] is None else f"{r['failure_differs_share']:.3f}"
        table.add_row(
            r["band"],
            f"{r['failure_share']:.3f}",
            f"{r['mean_sinr_db']:.1f}",
            f"{r['los_share']:.3f}",
            differ,
            f"{r['mean_samples']:.0f}",
            f"{r['build_s']:.2f}",
        )
    return table


@click.command("build-city")
@city_options
@click.option("--bands", default="sub6,mmwave", show_default=True, help="Bands to build.")
@out_option("Map file [default: WORKDIR/cities/ENV-seedN.h5].")
@click.option("--force", is_flag=True, help="Rebuild even if a valid file exists.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option(
    "--check/--no-check",
    default=True,
    show_default=True,
    help="After a build, report the validity checks (oracle and greedy success).",
)
def build_city(
    env, scenario_file, seed, samples, cell_size, workdir, bands, out, force, quiet, check
):
    """Generate a city, place its sites and compute the outage maps (cached in HDF5).

    A valid existing file (same resolved config hash) is reused; a stale or damaged one is
    rebuilt. Files are replaced atomically, so an interrupted build leaves the old file intact.

    \b
    Examples:
      uavtl build-city --env highrise
      uavtl build-city --env urban --seed 3 --samples 2000 --bands sub6
      uavtl build-city --scenario my_city.yaml --out maps/my_city.h5 --force
    """
    from uavtl_cli.maps.cache import check_map_target, default_map_path, ensure_city_map

    band_list = parse_bands(bands)
    cfg = resolve_city_config(env, scenario_file, seed, samples, cell_size)
    path = Path(out) if out else default_map_path(workdir, cfg)
    check_writable(path)
    if out:
        check_map_target(path)
    t0 = time.perf_counter()
    with progress_bar(quiet) as progress:
        city, status = ensure_city_map(
            cfg, path, band_list, force=force, progress=band_progress(progress)
        )
    elapsed = time.perf_counter() - t0
    console().print(_summary_table(city, status, elapsed))
    verb = "reused existing" if status == "reused" else "wrote"
    console().print(f"{verb} {path}" + ("" if status in ("reused", "built") else f" [{status}]"))
    if check and status != "reused":
        from uavtl_cli.evaluation.evaluate import scenario_validity

        console().print(validity_table(city, scenario_validity(city)))


@click.command("plot-city")
@city_options
@click.option(
    "--map",
    "map_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Plot this map file instead of the scenario's cached map.",
)
@out_option("PNG path [default: WORKDIR/cities/ENV-seedN.png; with --map, beside the map file].")
def plot_city(env, scenario_file, seed, samples, cell_size, workdir, map_file, out):
    """Write a PNG: buildings and sites, and per band the SINR map with failure cells outlined.

    Without --map the scenario's map is built first if the cache lacks it.

    \b
    Examples:
      uavtl plot-city --env highrise
      uavtl plot-city --map uavtl-work/cities/urban-seed0.h5 --out urban.png
    """
    from uavtl_cli.maps.cache import default_map_path
    from uavtl_cli.plotting.city_plot import plot_city_map

    city = load_city(env, scenario_file, seed, samples, cell_size, workdir, map_file)
    if map_file:
        default_png = Path(map_file).with_suffix(".png")
    else:
        default_png = default_map_path(workdir, city.cfg).with_suffix(".png")
    png = Path(out) if out else default_png
    check_png_target(png)
    plot_city_map(city, png)
    console().print(f"wrote {png}")


def validity_table(city, results: list[dict]):
    from rich.table import Table

    table = Table(title=f"{city.cfg['name']}: scenario validity")
    for col in (
        "band",
        "oracle",
        "greedy",
        "greedy/oracle",
        "failure share",
        "bands differ",
        "checks",
    ):
        table.add_column(col, justify="left" if col in ("band", "checks") else "right")
    for r in results:
        failed = [k for k, ok in r["checks"].items() if not ok]
        verdict = "all pass" if not failed else "FAIL: " + "; ".join(failed)
        differ = "-" if r["bands_differ"] is None else f"{r['bands_differ']:.3f}"
        table.add_row(
            r["band"],
            f"{r['oracle_success']:.3f}",
            f"{r['greedy_success']:.3f}",
            f"{r['greedy_over_oracle']:.3f}",
            f"{r['failure_share']:.3f}",
            differ,
            verdict,
        )
    return table
