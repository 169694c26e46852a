"""The `uavtl` command line (spec 12): version, help, build-city/plot-city, one-line errors.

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
import yaml
from click.testing import CliRunner

import uavtl_cli
from tests.cli_helpers import URBAN_SITES
from uavtl_cli.cli.main import cli
from uavtl_cli.config.scenario import load_scenario
from uavtl_cli.config.schema import SCHEMA
from uavtl_cli.maps.builder import BANDS
from uavtl_cli.maps.cache import read_city_map

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# As root, os.access() says every folder is writable, so only the OS call itself can fail; the
# tests below cover that case (as another user the early check catches these paths).
AS_ROOT = os.geteuid() == 0


def _mission_fit(area: float) -> dict:
    """A mission goal inside the area, where the schema has one (its default lies at 700-800 m)."""
    if "goal_m" in SCHEMA.get("mission", {}):
        return {"mission": {"goal_m": [0.7 * area, 0.8 * area]}}
    return {}


def small_scenario(**changes) -> dict:
    """The small test city as scenario-file data (keys as in scenarios/urban.yaml)."""
    data = {
        "name": "small",
        "description": "tiny test city",
        "seed": 0,
        "area_m": 200,
        "altitude_m": 100,
        "cell_size_m": 10,
        "city": {"alpha": 0.3, "beta": 500, "gamma_m": 15, "height_cap_m": 90},
        "sites": {"height_m": 25, "positions_m": [[100, 100]]},
        "map": {"samples": 200},
        **_mission_fit(200),
    }
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return data


def write_scenario(folder: Path, name: str = "small.yaml", **changes) -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(small_scenario(**changes), sort_keys=False))
    return path


def cli_env(workdir: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("UAVTL_DEBUG", "UAVTL_WORKDIR")}
    # wide, plain output so that table headers are not wrapped
    env.update(UAVTL_WORKDIR=str(workdir), UAVTL_NO_PROGRESS="1", COLUMNS="200")
    return env


def uavtl(workdir: Path, *args: str, cwd: Path | None = None, timeout: float = 180):
    """Run `python -m uavtl_cli ARGS` as a user would; returns the CompletedProcess."""
    return subprocess.run(
        [sys.executable, "-m", "uavtl_cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=cli_env(workdir),
        cwd=cwd or workdir.parent,
        timeout=timeout,
    )


def assert_one_line_error(res, code: int = 2, *needles: str) -> str:
    """Exit ``code``, stderr exactly one line starting with 'error:', no traceback."""
    detail = f"rc={res.returncode}\nstdout={res.stdout!r}\nstderr={res.stderr!r}"
    assert res.returncode == code, detail
    assert "Traceback" not in res.stderr, detail
    lines = res.stderr.splitlines()
    assert len(lines) == 1, detail
    line = lines[0]
    assert line.startswith("error: "), detail
    for needle in needles:
        assert needle in line, (needle, line)
    return line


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


def test_group_help_lists_commands():
    result = CliRunner().invoke(cli, ["--help"], prog_name="uavtl")
    assert result.exit_code == 0, result.output
    assert "Usage: uavtl" in result.output
    for command in ("build-city", "plot-city"):
        assert command in result.output
    assert "--version" in result.output


def test_group_help_has_examples():
    result = CliRunner().invoke(cli, ["--help"], prog_name="uavtl")
    assert result.exit_code == 0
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


def test_plot_city_from_map_file(built, tmp_path):
    assert built["res"].returncode == 0, built["res"].stderr
    png = tmp_path / "figs" / "city.png"
    res = uavtl(built["workdir"], "plot-city", "--map", built["map"], "--out", png)
    assert res.returncode == 0, res.stderr
    assert f"wrote {png}" in res.stdout
    _assert_png(png)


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


# ----------------------------------------------------------------------------- bad input


def _yaml_case(text: str):
    def make(folder: Path) -> list[str]:
        path = folder / "bad.yaml"
        path.write_text(text)
        return ["build-city", "--scenario", str(path)]

    return make


def _scenario_case(**changes):
    def make(folder: Path) -> list[str]:
        return ["build-city", "--scenario", str(write_scenario(folder, "bad.yaml", **changes))]

    return make


def _flags_case(*flags: str):
    def make(folder: Path) -> list[str]:
        return ["build-city", "--scenario", str(write_scenario(folder)), *flags]

    return make


def _out_under_file(folder: Path) -> list[str]:
    blocker = folder / "a-file"
    blocker.write_text("not a folder")
    return ["build-city", "--scenario", str(write_scenario(folder)), "--out", str(blocker / "y.h5")]


BAD_INPUT = {
    # name: (argument builder, substrings the one error line must contain)
    "malformed-yaml": (_yaml_case("name: small\ncity: {alpha: [0.3\n"), ["bad.yaml", "YAML"]),
    "top-level-list": (_yaml_case("- 1\n- 2\n"), ["bad.yaml", "mapping"]),
    "unknown-key": (_scenario_case(colour="red"), ["bad.yaml", "colour"]),
    "unknown-nested-key": (_scenario_case(city={"alfa": 0.3}), ["bad.yaml", "city.alfa"]),
    "wrong-type": (_scenario_case(city={"alpha": "lots"}), ["bad.yaml", "city.alpha"]),
    "wrong-type-bool": (_scenario_case(map={"adaptive": "yes please"}), ["map.adaptive"]),
    "out-of-range": (_scenario_case(city={"alpha": 2.0}), ["bad.yaml", "city.alpha", "range"]),
    "site-outside-area": (
        _scenario_case(sites={"positions_m": [[5000, 5]]}),
        ["sites.positions_m"],
    ),
    "missing-scenario-file": (
        lambda f: ["build-city", "--scenario", str(f / "nope.yaml")],
        ["nope.yaml"],
    ),
    "negative-cell-size": (_flags_case("--cell-size", "-5"), ["cell_size_m"]),
    "zero-samples": (_flags_case("--samples", "0"), ["map.samples"]),
    "non-integer-seed": (_flags_case("--seed", "abc"), ["--seed"]),
    "unknown-env": (lambda f: ["build-city", "--env", "nowhere"], ["nowhere"]),
    "unknown-band": (_flags_case("--bands", "sub6,lte"), ["lte"]),
    "empty-bands": (_flags_case("--bands", ","), ["band"]),
    "out-parent-is-file": (_out_under_file, ["not writable"]),
    "out-under-proc": (_flags_case("--out", "/proc/x/y.h5"), ["/proc/x"]),
    "plot-unknown-env": (lambda f: ["plot-city", "--env", "nowhere"], ["nowhere"]),
    "plot-bad-yaml": (lambda f: ["plot-city", *_yaml_case("a: [\n")(f)[1:]], ["bad.yaml"]),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_is_one_line_exit_2(case, tmp_path):
    make, needles = BAD_INPUT[case]
    args = make(tmp_path)
    res = uavtl(tmp_path / "work", *args)
    assert_one_line_error(res, 2, *needles)
    assert not list(tmp_path.rglob("*.h5")), "nothing is written on bad input"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["no-such-command"], "no-such-command"),
        (["build-city", "--no-such-option"], "--no-such-option"),
        (["plot-city", "--bogus", "1"], "--bogus"),
        (["build-city", "--env"], "--env"),
        (["--no-such-global-option"], "--no-such-global-option"),
    ],
)
def test_usage_errors_are_one_line_exit_2(args, needle, tmp_path):
    assert_one_line_error(uavtl(tmp_path / "work", *args), 2, needle)


def test_bare_uavtl_shows_help(tmp_path):
    # A bare `uavtl` is not bad input: it prints the help (with examples) and exits 0.
    res = uavtl(tmp_path / "work")
    assert res.returncode == 0 and res.stderr == ""
    assert res.stdout.startswith("Usage: uavtl") and "Examples" in res.stdout


def test_uncreatable_out_folder_fails_before_building(tmp_path):
    slow = write_scenario(
        tmp_path,
        "slow.yaml",
        area_m=1000,
        map={"samples": 20000, "adaptive": False},  # minutes on 2 cores; killed after 4 s
        sites={"positions_m": URBAN_SITES},
    )
    try:
        res = uavtl(
            tmp_path / "work", "build-city", "--scenario", slow, "--out", "/proc/x/y.h5", timeout=4
        )
    except subprocess.TimeoutExpired:
        pytest.fail("build-city spent > 4 s building a map it cannot write")
    assert_one_line_error(res, 2)


def test_unwritable_out_file_is_exit_2(tmp_path):
    res = uavtl(
        tmp_path / "work",
        "build-city",
        "--scenario",
        write_scenario(tmp_path),
        "--out",
        "/proc/y.h5",
    )
    assert_one_line_error(res, 2)


def test_unwritable_png_is_exit_2(built, tmp_path):
    assert built["res"].returncode == 0, built["res"].stderr
    res = uavtl(tmp_path / "work", "plot-city", "--map", built["map"], "--out", "/proc/y.png")
    assert_one_line_error(res, 2)


# ----------------------------------------------------------------------------- in-process errors


def _invoke(monkeypatch, exc: BaseException, env: dict | None = None):
    """build-city with ensure_city_map raising ``exc`` (CliRunner catches the SystemExit)."""
    import uavtl_cli.maps.cache as cache

    env = {"UAVTL_DEBUG": None, **(env or {})}

    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr(cache, "ensure_city_map", boom)
    return CliRunner().invoke(
        cli, ["build-city", "--env", "urban", "--quiet", "--workdir", "unused"], env=env
    )


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_library_error_exit_codes(monkeypatch, in_tmp):
    from uavtl_cli.errors import BadInputError, CacheError, UavtlError

    for exc, code in (
        (BadInputError("bad thing"), 2),
        (CacheError("x.h5: damaged"), 2),
        (UavtlError("runtime trouble"), 1),
    ):
        result = _invoke(monkeypatch, exc)
        assert result.exit_code == code, result.output
        assert result.stderr.splitlines() == [f"error: {exc}"]


def test_unexpected_exception_is_one_line_exit_1(monkeypatch, in_tmp):
    result = _invoke(monkeypatch, RuntimeError("multi\nline\nmessage"))
    assert result.exit_code == 1
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: internal error: RuntimeError")
    assert "UAVTL_DEBUG" in lines[0]
    debug = _invoke(monkeypatch, RuntimeError("boom"), env={"UAVTL_DEBUG": "1"})
    assert isinstance(debug.exception, RuntimeError)  # the traceback is there when asked for


def test_keyboard_interrupt_exit_130(monkeypatch, in_tmp):
    result = _invoke(monkeypatch, KeyboardInterrupt())
    assert result.exit_code == 130
    assert [ln for ln in result.stderr.splitlines() if ln.strip()] == ["error: interrupted"]


def test_keyboard_interrupt_is_exactly_one_line(monkeypatch, in_tmp):
    result = _invoke(monkeypatch, KeyboardInterrupt())
    assert result.stderr == "error: interrupted\n"
