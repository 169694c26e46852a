"""Run folders for the tests that damage them: a finished tiny run made through the CLI,
private copies of it, byte snapshots, and the one-line error check."""

from __future__ import annotations

import shutil
from pathlib import Path

import yaml

from tests.cli_helpers import run_uavtl
from tests.test_training import SCENARIO, SMALL


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def one_line_error(res, *needles: str) -> str:
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:"), res.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def make_trained(tmp_path_factory):
    """A finished 4-episode robust run ``run1`` of the tiny city, made through the CLI: (root,
    scenario file, training config file, work directory). Test modules wrap it in a
    module-scoped ``trained`` fixture."""
    root = tmp_path_factory.mktemp("safety")
    scen = root / "tiny.yaml"
    scen.write_text(yaml.safe_dump(SCENARIO))
    small = root / "small.yaml"
    small.write_text(yaml.safe_dump({**SMALL, "episodes": 4}))
    work = root / "w"
    res = run_uavtl(
        "train", "--scenario", str(scen), "--config", str(small), "--quiet", workdir=work
    )
    assert res.returncode == 0, res.stderr
    return root, scen, small, work


def copy_run(trained, tmp_path) -> tuple[Path, Path]:
    """A private copy of the trained work directory, for a test to damage."""
    root, scen, small, work = trained
    mine = tmp_path / "w"
    shutil.copytree(work, mine)
    return mine, mine / "runs" / "run1"
