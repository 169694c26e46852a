"""The `uavtl` command line (docs/model.md, section 12): version, help, build-city/plot-city,
one-line errors.

Error behaviour is checked through real subprocesses (`python -m uavtl_cli`), because the
one-line handling lives in ``UavtlGroup.main``, which calls ``sys.exit``. Cities are tiny
(200 m x 200 m, 20 x 20 cells, one site, 200 samples).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import uavtl_cli
from tests.cli_helpers import assert_one_line_error, cli_env, uavtl, write_scenario
from uavtl_cli.cli.main import cli
from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.maps.builder import BANDS
from uavtl_cli.maps.cache import read_city_map

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# As root, os.access() says every folder is writable, so only the OS call itself can fail; the
# tests below cover that case (as another user the early check catches these paths).
AS_ROOT = os.geteuid() == 0


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One `uavtl build-city --scenario small.yaml` (default path under the work directory)."""
    root = tmp_path_factory.mktemp("cli")
    workdir = root / "work"
    scenario = write_scenario(root)
    t0 = time.perf_counter()
    res = uavtl(workdir, "build-city", "--scenario", scenario)
    wall = time.perf_counter() - t0
    return {
        "root": root,
        "workdir": workdir,
        "scenario": scenario,
        "res": res,
        "wall": wall,
        "map": workdir / "cities" / "small-seed0.h5",
    }


# ----------------------------------------------------------------------------- version and help


def test_version_subprocess(tmp_path):
    res = uavtl(tmp_path / "work", "--version")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"uavtl {uavtl_cli.__version__}"
    assert re.fullmatch(r"uavtl \d+\.\d+\.\d+\S*", res.stdout.strip())
    assert res.stderr == ""


def test_version_clirunner():
    result = CliRunner().invoke(cli, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"uavtl {uavtl_cli.__version__}"


@pytest.mark.parametrize("command", ["build-city", "plot-city"])
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_command_help(command, flag):
    result = CliRunner().invoke(cli, [command, flag], prog_name="uavtl")
    assert result.exit_code == 0, result.output
    assert f"Usage: uavtl {command}" in result.output
    assert "Examples" in result.output
    assert f"uavtl {command} " in result.output.split("Examples", 1)[1]
    for option in ("--env", "--scenario", "--seed", "--samples", "--cell-size", "--workdir"):
        assert option in result.output


def test_group_help_lists_commands_and_examples():
    result = CliRunner().invoke(cli, ["--help"], prog_name="uavtl")
    assert result.exit_code == 0, result.output
    assert "Usage: uavtl" in result.output
    for command in ("build-city", "plot-city", "check-city", "train", "transfer", "eval"):
        assert command in result.output
    assert "--version" in result.output
    assert "Examples" in result.output


def test_help_subprocess_is_light(tmp_path):
    """`uavtl --help` answers without importing the heavy modules (conventions: lazy imports)."""
    code = (
        "import sys\n"
        "from uavtl_cli.cli.main import cli\n"
        "try:\n"
        "    cli.main(['--help'])\n"
        "except SystemExit as exc:\n"
        "    assert exc.code in (0, None), exc.code\n"
        "heavy = [m for m in ('numba', 'h5py', 'matplotlib', 'torch') if m in sys.modules]\n"
        "print('HEAVY', heavy)\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=cli_env(tmp_path),
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "Examples" in uavtl(tmp_path, "build-city", "--help").stdout
    assert "HEAVY []" in res.stdout, res.stdout


# ----------------------------------------------------------------------------- build-city


@pytest.mark.slow
def test_build_city_table_and_file(built):
    res = built["res"]
    print(f"first build-city: {built['wall']:.2f} s wall")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    out = res.stdout
    assert "failure share" in out
    for band in BANDS:
        assert re.search(rf"^\W*{band}\b", out, re.M), out
    assert "small (seed 0): built in" in out
    assert f"wrote {built['map']}" in out
    city = read_city_map(built["map"], load_scenario(path=built["scenario"]), bands=list(BANDS))
    assert sorted(city.bands) == sorted(BANDS)
    assert city.no_fly.shape == (20, 20)
    assert not list(built["map"].parent.glob(".*.tmp-*"))
    # the table's failure share and band difference are the written map's, band by band
    differ = (city.bands["sub6"].failure != city.bands["mmwave"].failure).mean()
    for band in BANDS:
        line = next(x for x in out.splitlines() if re.match(rf"^\W*{band}\b", x))
        cells = [c.strip() for c in re.split(r"[│|]", line) if c.strip()]
        assert cells[0] == band and cells[1] == f"{city.bands[band].failure.mean():.3f}", line
        assert cells[4] == f"{differ:.3f}", line


@pytest.mark.slow
def test_build_city_second_run_reuses_quickly(built):
    assert built["res"].returncode == 0, built["res"].stderr
    before = built["map"].stat()
    t0 = time.perf_counter()
    res = uavtl(built["workdir"], "build-city", "--scenario", built["scenario"])
    wall = time.perf_counter() - t0
    print(f"second build-city (reused): {wall:.2f} s wall for the whole command")
    assert res.returncode == 0, res.stderr
    assert "reused" in res.stdout
    assert f"reused existing {built['map']}" in res.stdout
    assert "failure share" in res.stdout
    m = re.search(r"reused in ([0-9.]+) s", res.stdout)
    assert m, res.stdout
    assert float(m.group(1)) < 1.0  # the command's own time for finding and reading the map
    assert wall < 3.0  # includes Python start-up
    after = built["map"].stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)


@pytest.mark.slow
def test_build_city_stale_and_force(tmp_path):
    workdir = tmp_path / "work"
    scenario = write_scenario(tmp_path)
    out = tmp_path / "maps" / "c.h5"
    first = uavtl(workdir, "build-city", "--scenario", scenario, "--out", out, "--bands", "sub6")
    assert first.returncode == 0, first.stderr
    assert re.search(r"^\W*sub6\b", first.stdout, re.M), first.stdout
    assert not re.search(r"^\W*mmwave\b", first.stdout, re.M), first.stdout
    assert list(read_city_map(out).bands) == ["sub6"]
    # a map-relevant flag makes the file stale
    stale = uavtl(
        workdir,
        "build-city",
        "--scenario",
        scenario,
        "--out",
        out,
        "--bands",
        "sub6",
        "--samples",
        "300",
    )
    assert stale.returncode == 0, stale.stderr
    assert "rebuilt (" in stale.stdout and "other settings" in stale.stdout, stale.stdout
    assert read_city_map(out).bands["sub6"].attrs["samples"] == 300
    # --force always rebuilds
    forced = uavtl(
        workdir,
        "build-city",
        "--scenario",
        scenario,
        "--out",
        out,
        "--bands",
        "sub6",
        "--samples",
        "300",
        "--force",
    )
    assert forced.returncode == 0, forced.stderr
    assert "rebuilt (forced)" in forced.stdout
    # a description change is not map-relevant: reused
    other = write_scenario(tmp_path, "other.yaml", description="changed text", map={"samples": 300})
    reused = uavtl(workdir, "build-city", "--scenario", other, "--out", out, "--bands", "sub6")
    assert reused.returncode == 0, reused.stderr
    assert "reused" in reused.stdout, reused.stdout
    assert not workdir.exists() or not list(workdir.rglob("*.h5"))  # --out was honoured


@pytest.mark.slow
def test_workdir_flag_overrides_environment(tmp_path):
    scenario = write_scenario(tmp_path)
    flag_dir = tmp_path / "flag-work"
    res = uavtl(
        tmp_path / "env-work",
        "build-city",
        "--scenario",
        scenario,
        "--bands",
        "sub6",
        "--workdir",
        flag_dir,
    )
    assert res.returncode == 0, res.stderr
    assert (flag_dir / "cities" / "small-seed0.h5").is_file()
    assert not (tmp_path / "env-work").exists()


# ----------------------------------------------------------------------------- plot-city


def _assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 10_000
    assert not list(path.parent.glob(f".{path.name}.tmp-*"))


@pytest.mark.slow
def test_plot_city_from_map_file(built, tmp_path):
    assert built["res"].returncode == 0, built["res"].stderr
    png = tmp_path / "figs" / "city.png"
    res = uavtl(built["workdir"], "plot-city", "--map", built["map"], "--out", png)
    assert res.returncode == 0, res.stderr
    assert f"wrote {png}" in res.stdout
    _assert_png(png)


@pytest.mark.slow
def test_plot_city_from_scenario_uses_cache(built):
    assert built["res"].returncode == 0, built["res"].stderr
    before = built["map"].stat().st_mtime_ns
    res = uavtl(built["workdir"], "plot-city", "--scenario", built["scenario"])
    assert res.returncode == 0, res.stderr
    png = built["workdir"] / "cities" / "small-seed0.png"
    assert f"wrote {png}" in res.stdout
    _assert_png(png)
    assert built["map"].stat().st_mtime_ns == before  # the cached map was reused, not rebuilt


def test_plot_city_truncated_map(built, tmp_path):
    assert built["res"].returncode == 0, built["res"].stderr
    bad = tmp_path / "bad.h5"
    data = built["map"].read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    res = uavtl(tmp_path / "work", "plot-city", "--map", bad, "--out", tmp_path / "x.png")
    assert_one_line_error(res, 2, str(bad))
    assert not (tmp_path / "x.png").exists()


def test_plot_city_missing_map(tmp_path):
    res = uavtl(tmp_path / "work", "plot-city", "--map", tmp_path / "absent.h5")
    assert_one_line_error(res, 2, "absent.h5")


# ----------------------------------------------------------------------------- unwritable output


def test_unwritable_png_is_exit_2(built, tmp_path):
    assert built["res"].returncode == 0, built["res"].stderr
    res = uavtl(tmp_path / "work", "plot-city", "--map", built["map"], "--out", "/proc/y.png")
    assert_one_line_error(res, 2)
