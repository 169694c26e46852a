"""The `uavtl` command line's bad input: one-line errors and exit codes, nothing written.

Error behaviour is checked through real subprocesses (`python -m uavtl_cli`), because the
one-line handling lives in ``UavtlGroup.main``, which calls ``sys.exit``; the in-process cases
raise inside a command run by click's CliRunner.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from tests.cli_helpers import (
    URBAN_SITES,
    assert_one_line_error,
    small_scenario,
    uavtl,
    write_scenario,
)
from uavtl_cli.cli.main import cli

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


def _named_scenario(name: str):
    def make(folder: Path) -> list[str]:
        path = folder / "bad.yaml"
        path.write_text(yaml.safe_dump(small_scenario(name=name), sort_keys=False))
        return ["build-city", "--scenario", str(path)]

    return make


def _not_utf8_yaml(folder: Path) -> list[str]:
    path = folder / "bad.yaml"
    path.write_bytes(b"name: \xff\xfe\x00\x81 binary\n")
    return ["build-city", "--scenario", str(path)]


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
    "not-utf8-yaml": (_not_utf8_yaml, ["bad.yaml", "UTF-8"]),
    "duplicate-key": (
        _yaml_case("name: a\nseed: 1\nseed: 2\n"),
        ["bad.yaml", "duplicate key 'seed'"],
    ),
    "name-with-path": (_named_scenario("../../evil"), ["bad.yaml", "name", "../../evil"]),
    "name-like-an-option": (_named_scenario("-rf"), ["bad.yaml", "name"]),
    "env-with-a-scenario-file": (  # it renamed the file's city and overwrote that city's map
        lambda f: ["build-city", "--scenario", str(write_scenario(f)), "--env", "highrise"],
        ["--env and --scenario exclude each other"],
    ),
    "empty-env": (lambda f: ["build-city", "--env", ""], ["unknown env ''"]),
    "grid-too-large": (_flags_case("--cell-size", "0.05"), ["cell_size_m", "16,000,000 cells"]),
    "out-parent-is-file": (_out_under_file, ["not writable", "is a file"]),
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


@pytest.mark.slow
@pytest.mark.parametrize("content", [b"my notes\n", b""])
def test_out_over_a_file_that_is_not_a_map_is_refused(tmp_path, content):
    """--out may name any file: one that is not a uavtl map is kept, even with --force (which
    rebuilds maps; it replaced a run's config.yaml with a map)."""
    notes = tmp_path / "notes.txt"
    notes.write_bytes(content)
    scen = write_scenario(tmp_path)
    args = ["build-city", "--scenario", scen, "--out", str(notes)]
    for force in ([], ["--force"]):
        res = uavtl(tmp_path / "work", *args, *force)
        assert_one_line_error(res, 2, "notes.txt", "not a uavtl map", "delete it")
        assert notes.read_bytes() == content


def test_out_over_another_tools_hdf5_is_refused(tmp_path):
    import h5py
    import numpy as np

    other = tmp_path / "data.h5"
    with h5py.File(other, "w") as f:
        f.create_dataset("x", data=np.arange(3))
    before = other.read_bytes()
    scen = write_scenario(tmp_path)
    res = uavtl(tmp_path / "work", "build-city", "--scenario", scen, "--out", str(other))
    assert_one_line_error(res, 2, "data.h5", "not a uavtl map")
    assert other.read_bytes() == before


def test_a_folder_at_the_map_path_is_refused_before_building(tmp_path):
    scen = write_scenario(tmp_path)
    blocker = tmp_path / "work" / "cities" / "small-seed0.h5"
    blocker.mkdir(parents=True)
    res = uavtl(tmp_path / "work", "build-city", "--scenario", scen, timeout=20)
    assert_one_line_error(res, 2, "is a folder")
    assert blocker.is_dir()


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


def test_keyboard_interrupt_is_exactly_one_line_and_exit_130(monkeypatch, in_tmp):
    result = _invoke(monkeypatch, KeyboardInterrupt())
    assert result.exit_code == 130
    assert result.stderr == "error: interrupted\n"
