"""``plot-paths``'s figure holds the flights it says it does: one line per start, the rollout's
own positions up to the step the flight ended, green exactly where it succeeded."""

from __future__ import annotations

import numpy as np

from uavtl_cli.evaluation.rollout import evaluation_starts, rollout
from uavtl_cli.plotting import paths_plot
from uavtl_cli.policies import make_yardstick
from uavtl_cli.sim.world import world_from_city


def test_each_drawn_path_is_its_rollout_and_coloured_by_its_outcome(
    small_city, tmp_path, monkeypatch
):
    world = world_from_city(small_city, "mmwave", failure_budget=0)  # no failure allowed
    starts = evaluation_starts(world, 12, 5)
    trajectory: list = []
    episodes = rollout(make_yardstick("greedy"), world, starts, 5, trajectory=trajectory)
    assert 0 < episodes.success.sum() < len(starts)  # both colours are checked below
    drawn = {}
    monkeypatch.setattr(paths_plot, "save_figure", lambda fig, path: drawn.setdefault("fig", fig))
    paths_plot.plot_paths_png(small_city, world, trajectory, episodes, tmp_path / "p.png")
    ax = drawn["fig"].axes[0]
    paths = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    assert len(paths) == len(starts)
    traj = np.stack(trajectory)
    for k, line in enumerate(paths):
        pts = np.column_stack([line.get_xdata(), line.get_ydata()])
        assert pts.shape[0] == episodes.steps[k] + 1
        np.testing.assert_allclose(pts[0], starts[k])  # it starts at its start
        np.testing.assert_allclose(pts, traj[: episodes.steps[k] + 1, k])
        # every move is one lattice step (or none, where a move is refused)
        hops = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert np.all(np.isclose(hops, world.step_m) | np.isclose(hops, 0.0))
        assert line.get_color() == ("green" if episodes.success[k] else "darkorange")
    n_ok = int(episodes.success.sum())
    assert f"{n_ok}/{len(starts)} successful" in ax.get_title()
