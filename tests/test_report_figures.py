"""``uavtl report``'s figures checked on what they draw, against the synthetic run folders of
``tests/report_fixtures.py``: the failure bars, the curve helpers, and the lines of figures 1
and 5 (the files themselves are checked in ``tests/test_report.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.report_fixtures import make_fixture_workdir, matching, sd
from uavtl_cli.report.collect import collect_runs, default_d_th
from uavtl_cli.report.figures import aggregate_curves, failure_bars, moving_average


@pytest.fixture(scope="module")
def fixture(tmp_path_factory):
    work = tmp_path_factory.mktemp("reportfigures")
    return work, make_fixture_workdir(work)


def test_failure_bars_average_finished_teachers_over_seeds(fixture):
    work, runs = fixture
    infos, _, _ = collect_runs([work])
    bars = failure_bars(infos, lambda env: default_d_th(env, infos))
    assert set(bars) == {(e, a) for e in ("highrise", "urban") for a in ("robust", "dueling")}
    for (env, algo), (mean, band, n) in bars.items():
        group = matching(runs, env=env, algo=algo, kind="teacher", d_th=10, finished=True)
        values = [r.episodes["failures"].mean() for r in group]
        assert n == len(values) == 2  # the unfinished highrise seed 2 is left out
        assert mean == pytest.approx(np.mean(values)) and band == pytest.approx(sd(values))


def _mean_curve(group):
    """Per evaluation episode, the mean success over the runs that have it."""
    by_episode = {}
    for r in group:
        for e, v in zip(r.evals["episode"], r.evals["success_rate"], strict=True):
            by_episode.setdefault(int(e), []).append(v)
    return sorted(by_episode), [np.mean(by_episode[e]) for e in sorted(by_episode)]


def _drawn_panels(monkeypatch, draw):
    """The visible panels of the figure ``draw()`` makes, by environment, captured before it
    is written."""
    from uavtl_cli.report.figures import common

    drawn = {}
    monkeypatch.setattr(common, "save_figure", lambda fig, out: drawn.setdefault("fig", fig))
    draw()
    axes = [ax for ax in drawn["fig"].axes if ax.get_visible()]
    return {ax.get_title().split(" /")[0]: ax for ax in axes}


@pytest.mark.slow
@pytest.mark.parametrize("figure", ["fig1", "fig5"])
def test_figure_lines_are_the_mean_over_seeds_of_the_runs_curves(
    fixture, tmp_path, monkeypatch, figure
):
    """Not only a PNG: each line of figures 1 and 5 is, panel by panel, the mean over seeds of
    the fixture's evaluation curves of the runs it names (checked on the drawn figure)."""
    from uavtl_cli.report.figures import fig_success_curves, fig_transfer_curves

    work, runs = fixture
    infos, _, _ = collect_runs([work])

    def d_th_of(env):
        return default_d_th(env, infos)

    if figure == "fig1":
        panels = _drawn_panels(monkeypatch, lambda: fig_success_curves(infos, tmp_path, d_th_of))
        groups = {f"{a}": dict(algo=a, kind="teacher", d_th=10) for a in ("robust", "dueling")}
    else:
        panels = _drawn_panels(monkeypatch, lambda: fig_transfer_curves(infos, tmp_path, d_th_of))
        groups = {}
        for a in ("robust", "dueling"):
            groups[f"transfer, {a} teacher"] = dict(algo=a, kind="transfer", d_th=10)
            groups[f"scratch {a}"] = dict(algo=a, kind="scratch", d_th=10)
    assert sorted(panels) == ["highrise", "urban"]
    for env, ax in panels.items():
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        for label, match in groups.items():
            group = [r for r in matching(runs, env=env, **match) if r.ablation in ("-", "full")]
            line = lines[f"{label} (n={len(group)})"]
            x, want = _mean_curve(group)
            assert np.asarray(line.get_xdata()).tolist() == x
            assert np.asarray(line.get_ydata()) == pytest.approx(want)


def test_curve_helpers():
    y = np.arange(10, dtype=float)
    ma = moving_average(y, 3)
    assert ma[:3] == pytest.approx([0.0, 0.5, 1.0])
    assert ma[3:] == pytest.approx(np.convolve(y, np.ones(3) / 3, mode="valid")[1:])
    x, mean, band, n = aggregate_curves(
        [(np.array([0, 50, 100]), np.array([0.1, 0.5, 0.7])), (np.array([0, 50]), [0.3, 0.7])]
    )
    assert list(x) == [0, 50, 100] and list(n) == [2, 2, 1]
    assert mean == pytest.approx([0.2, 0.6, 0.7])
    assert band == pytest.approx([np.std([0.1, 0.3], ddof=1), np.std([0.5, 0.7], ddof=1), 0.0])
