"""The 3D trajectory figure on a synthetic run record (positions (T+1, N, 3))."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.patches import Circle, Rectangle

from eospp.results.figures import plot_trajectory_3d
from eospp.world.record import Outcome, RunResult


def synthetic_run(steps: int = 30, n: int = 8, outcome: Outcome = Outcome.SUCCESS
                  ) -> RunResult:
    """A run of n UAVs flying straight and climbing from a block to a ring, one moving
    sphere; built from arrays directly, no planner."""
    rng = np.random.default_rng(5)
    start = np.column_stack([rng.uniform(10.0, 14.0, (n, 2)), rng.uniform(4.0, 8.0, n)])
    angles = 2.0 * np.pi * np.arange(n) / n
    targets = np.column_stack([30 + 10 * np.cos(angles), 30 + 10 * np.sin(angles),
                               np.full(n, 20.0)])
    s = np.linspace(0.0, 1.0, steps + 1)[:, None, None]
    positions = start + s * (targets - start)  # (T+1, N, 3)
    sphere0 = np.array([[25.0, 25.0, 12.0]])
    centers = sphere0 + np.linspace(0.0, 3.0, steps + 1)[:, None, None] * [1.0, 0.0, 0.5]
    return RunResult(
        scenario="synthetic-3d", planner="eospp", seed=0, outcome=outcome, tau=0.2,
        positions=positions, obstacle_centers=centers,
        assignment=np.tile(np.arange(n), (steps + 1, 1)), active=np.ones((steps + 1, n), bool),
        levels=np.full((steps, n), 2), headings=np.zeros((steps, n)), wind=np.zeros((steps, 3)),
        sum_distance=np.linspace(100.0, 0.0, steps), generations=np.ones(steps, int),
        evaluations=np.ones(steps, int), plan_time=np.zeros(steps),
        feasible=np.ones(steps, bool), min_separation=np.full(steps, 2.0),
        min_clearance=np.full(steps, 3.0), obstacle_radii=np.array([2.0]),
        target_points=targets, bounds=np.array([[0.0, 60.0], [0.0, 60.0], [0.0, 30.0]]))


def test_plot_trajectory_3d_draws_a_3d_view_and_top_and_side_projections(tmp_path):
    fig = plot_trajectory_3d(synthetic_run())
    view, top, side = fig.axes
    assert view.name == "3d"
    assert len(view.lines) == 8 and len(top.lines) >= 8 and len(side.lines) >= 8
    assert top.get_xlim() == (0.0, 60.0) and top.get_ylim() == (0.0, 60.0)
    assert side.get_ylim() == (0.0, 30.0) and side.get_ylabel() == "z (m)"
    assert any(isinstance(p, Circle) for p in side.patches)  # the sphere, seen from the side
    # the side view's path of UAV 0 is its x-z trace
    run = synthetic_run()
    x, z = side.lines[0].get_data()
    assert np.allclose(x, run.positions[:, 0, 0]) and np.allclose(z, run.positions[:, 0, 2])
    fig.savefig(tmp_path / "three.png")
    assert (tmp_path / "three.png").stat().st_size > 10_000


def test_plot_trajectory_3d_draws_cylinders_the_result_carries(tmp_path):
    @dataclasses.dataclass(frozen=True)
    class WithBuildings:  # a RunResult-like record with the 3D cylinder fields
        run: RunResult
        cylinder_centers: np.ndarray
        cylinder_radii: np.ndarray
        cylinder_z: np.ndarray

        def __getattr__(self, name):
            return getattr(self.run, name)

    result = WithBuildings(synthetic_run(outcome=Outcome.COLLISION),
                           np.array([[40.0, 40.0], [20.0, 45.0]]), np.array([4.0, 2.0]),
                           np.array([[0.0, 25.0], [0.0, 10.0]]))
    fig = plot_trajectory_3d(result, title="city")
    _, top, side = fig.axes
    rects = [p for p in side.patches if isinstance(p, Rectangle)]
    assert [(r.get_x(), r.get_y(), r.get_width(), r.get_height()) for r in rects] == [
        (36.0, 0.0, 8.0, 25.0), (18.0, 0.0, 4.0, 10.0)]
    assert sum(isinstance(p, Circle) for p in top.patches) == 2 + 2  # sphere + ring, 2 roofs
    assert "at collision" in [t.get_text() for t in top.get_legend().get_texts()]
    assert fig.get_suptitle() == "city"
    fig.savefig(tmp_path / "city.png")


def test_plot_trajectory_3d_refuses_2d_positions():
    run = synthetic_run()
    flat = dataclasses.replace(run, positions=run.positions[..., :2])
    with pytest.raises(ValueError, match=r"positions must have shape \(T\+1, N, 3\)"):
        plot_trajectory_3d(flat)


def test_the_2d_trajectory_title_is_not_cut_and_the_legend_hides_nothing():
    """A long scenario name: the title wraps inside the figure, and the legend sits below
    the axes (it covered the targets in the upper right corner)."""
    import dataclasses

    import eospp
    from eospp.results.figures import plot_trajectory

    scenario = eospp.builtin_scenario("calm")
    scenario = dataclasses.replace(scenario, name="a-rather-long-show-sequence-name",
                                   run=dataclasses.replace(scenario.run, max_steps=8))
    result = eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=2))
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = plot_trajectory(result)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    whole = fig.bbox
    ax = fig.axes[0]
    title = ax.title.get_window_extent(renderer)
    assert whole.x0 <= title.x0 and title.x1 <= whole.x1 and title.y1 <= whole.y1
    assert "after 8 steps" in ax.title.get_text()
    legend = fig.legends[0].get_window_extent(renderer)
    assert legend.y1 <= ax.get_window_extent(renderer).y0
    assert whole.x0 <= legend.x0 and legend.x1 <= whole.x1 and legend.y0 >= whole.y0


def test_a_3d_run_s_trajectory_figure_is_the_3d_drawing_wherever_it_is_asked_for():
    from eospp.experiments.figures import trajectory_figure
    from eospp.results.figures import plot_trajectory

    for fig in (plot_trajectory(synthetic_run()), trajectory_figure(synthetic_run(), 0)):
        assert fig.axes[0].name == "3d" and len(fig.axes) == 3
