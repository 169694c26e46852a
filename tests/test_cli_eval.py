"""``uavtl eval``, ``check-city`` and ``plot-paths`` end to end on a small city."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli_helpers import run_uavtl

SCENARIO = """
name: tiny
area_m: 300
city: {alpha: 0.5, beta: 300, gamma_m: 50}
sites: {positions_m: [[150, 150], [40, 260]]}
map: {samples: 300}
mission: {goal_m: [220, 240], max_steps: 60}
evaluation: {episodes: 60}
"""


def uavtl(*args, workdir: Path):
    return run_uavtl(*args, workdir=workdir, timeout=300)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    root = tmp_path_factory.mktemp("evalcli")
    (root / "tiny.yaml").write_text(SCENARIO)
    res = uavtl("build-city", "--scenario", str(root / "tiny.yaml"), workdir=root)
    assert res.returncode == 0, res.stderr
    assert "scenario validity" in res.stdout and "oracle" in res.stdout
    return root


@pytest.mark.slow
def test_eval_writes_four_files_and_table(work):
    out = work / "ev"
    res = uavtl(
        "eval",
        "--scenario",
        str(work / "tiny.yaml"),
        "--band",
        "mmwave",
        "--policy",
        "oracle",
        "--policy",
        "greedy",
        "--policy",
        "random",
        "--out",
        str(out),
        workdir=work,
    )
    assert res.returncode == 0, res.stderr
    assert "oracle" in res.stdout and "greedy" in res.stdout and "random" in res.stdout
    rows = json.loads((out / "eval.json").read_text())["rows"]
    assert [r["policy"] for r in rows] == ["oracle", "greedy", "random"]
    assert all(r["episodes"] == 60 and r["band"] == "mmwave" and r["env"] == "tiny" for r in rows)
    assert {p.name for p in out.iterdir()} == {"eval.json", "eval.csv", "eval.md", "eval.tex"}


@pytest.mark.slow
def test_eval_priced_tree_yardstick_on_request(work):
    out = work / "ev-tree"
    res = uavtl(
        "eval",
        "--scenario",
        str(work / "tiny.yaml"),
        "--policy",
        "oracle",
        "--policy",
        "priced-tree",
        "--out",
        str(out),
        workdir=work,
    )
    assert res.returncode == 0, res.stderr
    oracle, tree = json.loads((out / "eval.json").read_text())["rows"]
    assert tree["policy"] == "priced-tree"
    # the oracle solves every start that any policy can; a position-only table cannot beat it
    assert 0 < tree["success_rate"] <= oracle["success_rate"]


@pytest.mark.slow
def test_plot_paths_and_check_city(work):
    png = work / "p.png"
    res = uavtl(
        "plot-paths",
        "--scenario",
        str(work / "tiny.yaml"),
        "--band",
        "sub6",
        "--policy",
        "greedy",
        "--starts",
        "5",
        "--out",
        str(png),
        workdir=work,
    )
    assert res.returncode == 0, res.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_check_city_exits_1_exactly_when_a_spec_8_check_fails(work):
    """The tiny city is too easy (greedy solves everything at sub6, which holds no failure
    cell): check-city prints the failed checks and exits 1; a shipped scenario passes every
    check and exits 0."""
    from uavtl_cli.config.scenario import load_scenario
    from uavtl_cli.evaluation.evaluate import scenario_validity
    from uavtl_cli.maps.cache import default_map_path, read_city_map

    res = uavtl("check-city", "--scenario", str(work / "tiny.yaml"), workdir=work)
    assert res.returncode == 1, res.stderr
    cfg = load_scenario(path=work / "tiny.yaml")
    rows = scenario_validity(read_city_map(default_map_path(work, cfg)))
    sub6 = next(r for r in rows if r["band"] == "sub6")
    # derived from the row's own figures, against the validity thresholds (docs/model.md, section 8)
    assert sub6["failure_share"] < 0.05 and not sub6["checks"]["failures 5-40 %"]
    assert sub6["greedy_success"] > 0.75 * sub6["oracle_success"]
    assert not sub6["checks"]["greedy <= 0.75 oracle"]
    for row in rows:
        failed = [name for name, ok in row["checks"].items() if not ok]
        assert failed and f"FAIL: {'; '.join(failed)}" in res.stdout

    res = uavtl("check-city", "--env", "urban", "--samples", "500", workdir=work)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.count("all pass") == 2


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--env", "atlantis"], "unknown env 'atlantis'"),
        (["--band", "lte"], "'lte' is not one of"),
        (["--policy", "clever"], "unknown policy 'clever'"),
        (["--episodes", "0"], "--episodes"),
        (["--d-th", "-1"], "--d-th"),
    ],
)
def test_eval_bad_input(work, args, fragment):
    res = (
        uavtl("eval", "--scenario", str(work / "tiny.yaml"), *args, workdir=work)
        if (args[0] != "--env")
        else uavtl("eval", *args, workdir=work)
    )
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0]
    assert "Traceback" not in res.stderr


def test_eval_map_built_for_other_settings(work):
    other = work / "other.yaml"
    other.write_text(SCENARIO.replace("samples: 300", "samples: 301"))
    map_file = next((work / "cities").glob("tiny-seed0.h5"))
    res = uavtl("eval", "--scenario", str(other), "--map", str(map_file), workdir=work)
    assert res.returncode == 2
    assert res.stderr.startswith("error:") and "built for other settings" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_eval_of_a_run_repeats_its_final_evaluation(tmp_path_factory):
    """``eval --run NAME`` with the run's own number of episodes flies the same starts with the
    same weights as the final evaluation that training wrote: the same row, to the digit."""
    from tests.run_helpers import make_trained

    _, _, _, work = make_trained(tmp_path_factory)
    final = json.loads((work / "runs" / "run1" / "final_eval.json").read_text())["rows"][0]
    out = work / "again"
    n = str(final["episodes"])
    res = uavtl("eval", "--run", "run1", "--episodes", n, "--out", str(out), workdir=work)
    assert res.returncode == 0, res.stderr
    rows = json.loads((out / "eval.json").read_text())["rows"]
    mine = next(r for r in rows if r.get("run") == "run1")
    assert {k: mine[k] for k in final} == final
    # the yardsticks of the same city and band sit beside it, on the same starts
    assert {"oracle", "greedy"} <= {r["policy"] for r in rows}
    oracle = next(r for r in rows if r["policy"] == "oracle")
    assert oracle["success_rate"] == final["oracle_success_rate"]
