"""The congestion-aware lower bound (a flow cut): what it finds, and that it never exceeds an
optimum found by exhaustive search, a known closed-form optimum, or a flown run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eospp.geometry.distance import min_distance_over_step
from eospp.optimizers.budget import Budget
from eospp.results.bounds import congestion_lower_bound, cut_bound, find_cuts
from eospp.results.metrics import compute_metrics, makespan_lower_bound, result_summary
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.world.loop import run


def _wall(y: float, gap_centre: float, usable: float, keep: float, x_range: tuple[float, float]
          ) -> tuple[np.ndarray, np.ndarray]:
    """Keep-out discs (radius keep, overlapping) along y from side to side of x_range, a gap
    of the given usable width at gap_centre: centres (M, 2) m, radii (M,) m."""
    half = usable / 2 + keep
    xs = [*np.arange(gap_centre - half, x_range[0] - keep, -keep)[::-1],
          *np.arange(gap_centre + half, x_range[1] + keep, keep)]
    centers = np.array([[x, y] for x in xs])
    return centers, np.full(len(centers), keep)


def test_a_wall_with_one_opening_is_one_cut_of_its_usable_width():
    bounds = np.array([[0.0, 40.0], [0.0, 40.0]])
    centers, keep = _wall(20.0, 13.0, 3.0, 2.0, (0.0, 40.0))
    cuts = find_cuts(centers, keep, bounds)
    widths = sorted(round(w, 6) for c in cuts for w in (g.width for g in c.gaps) if w > 1e-3)
    assert widths[0] == pytest.approx(3.0)
    below, above = np.array([[5.0, 5.0], [30.0, 10.0]]), np.array([[5.0, 35.0], [30.0, 30.0]])
    wall = next(c for c in cuts if any(abs(g.width - 3.0) < 1e-6 for g in c.gaps))
    assert len(set(wall.side(below))) == 1 and len(set(wall.side(above))) == 1
    assert wall.side(below)[0] != wall.side(above)[0]


def test_no_obstacle_or_no_crosser_gives_no_bound():
    bounds = np.array([[0.0, 40.0], [0.0, 40.0]])
    assert find_cuts(np.zeros((0, 2)), np.zeros(0), bounds) == []
    centers, keep = _wall(20.0, 13.0, 3.0, 2.0, (0.0, 40.0))
    same_side = np.array([[5.0, 5.0], [10.0, 5.0]])
    for cut in find_cuts(centers, keep, bounds):
        assert cut_bound(cut, same_side, same_side + np.array([0.0, 8.0]), None, 1.5, 2.0, 0.2,
                         0.25) is None


# --- exhaustive search: two UAVs through a one-lane gap, on a lattice of moves ------------

H = 0.5  # m, lattice spacing
KEEP = 1.0  # m, keep-out radius of the two discs
D = 1.0  # m, separation
BOUNDS = np.array([[-2.3, 2.3], [-2.5, 2.5]])
CENTERS = np.array([[-1.3, 0.0], [1.3, 0.0]])  # a gap of usable width 0.6 m at x = 0


def _lattice() -> np.ndarray:
    xs = np.arange(-2.0, 2.0 + 1e-9, H)
    ys = np.arange(-2.5, 2.5 + 1e-9, H)
    pts = np.array([[x, y] for x in xs for y in ys])
    free = np.linalg.norm(pts[:, None] - CENTERS[None], axis=2).min(axis=1) >= KEEP
    return pts[free]


def _exhaustive_makespan(starts: np.ndarray, targets: np.ndarray, speed: float) -> int:
    """Least steps (τ = 1 s) in which the UAVs at starts reach the target set (any
    assignment), each step a move to a lattice point at most `speed` m away whose swept
    motion keeps the keep-out discs, the workspace and the separation D: breadth-first
    over the joint states."""
    pts = _lattice()
    index = {tuple(np.round(p, 6)): i for i, p in enumerate(pts)}
    n = len(pts)
    moves = np.array([[dx, dy] for dx in np.arange(-2, 3) * H for dy in np.arange(-2, 3) * H
                      if math.hypot(dx, dy) <= speed + 1e-9])
    succ = np.full((n, len(moves)), -1)
    for i, p in enumerate(pts):
        for k, mv in enumerate(moves):
            q = tuple(np.round(p + mv, 6))
            if q not in index:
                continue
            rel = p[None] - CENTERS  # swept clearance to each disc
            if (min_distance_over_step(rel, np.broadcast_to(mv, rel.shape)) >= KEEP).all():
                succ[i, k] = index[q]
    a0, b0 = (index[tuple(np.round(p, 6))] for p in starts)
    goal = {tuple(sorted(index[tuple(np.round(p, 6))] for p in targets))}
    seen = np.zeros((n, n), dtype=bool)
    seen[a0, b0] = True
    frontier = np.array([[a0, b0]])
    for step in range(1, 60):
        a, b = frontier[:, 0], frontier[:, 1]
        na = succ[a][:, :, None]  # (F, K, 1)
        nb = succ[b][:, None, :]  # (F, 1, K)
        ok = (na >= 0) & (nb >= 0)
        rel0 = (pts[a] - pts[b])[:, None, None, :]
        rel_move = moves[:, None, :] - moves[None, :, :]  # (K, K, 2)
        sep = min_distance_over_step(np.broadcast_to(rel0, (*ok.shape, 2)),
                                     np.broadcast_to(rel_move, (*ok.shape, 2)))
        ok &= sep >= D
        f, ka, kb = np.nonzero(ok)
        new = np.column_stack([succ[a[f], ka], succ[b[f], kb]])
        new = new[~seen[new[:, 0], new[:, 1]]]
        new = np.unique(new, axis=0)
        if not len(new):
            break
        seen[new[:, 0], new[:, 1]] = True
        if any(tuple(sorted(s)) in goal for s in new.tolist()):
            return step
        frontier = new
    raise AssertionError("no way found")


@pytest.mark.parametrize(("starts", "targets"), [
    ([[-0.5, -2.0], [0.5, -2.0]], [[-0.5, 2.0], [0.5, 2.0]]),
    ([[0.0, -1.0], [0.0, -2.0]], [[0.0, 1.0], [0.0, 2.0]]),
    ([[-1.0, -1.5], [1.0, -1.5]], [[0.0, 1.0], [0.0, 2.0]]),
])
def test_the_bound_never_exceeds_the_exhaustive_optimum(starts, targets):
    starts, targets = np.array(starts), np.array(targets)
    optimum = _exhaustive_makespan(starts, targets, speed=1.0)
    bounds = [cut_bound(c, starts, targets, None, D, 1.0, 1.0, 0.0)
              for c in find_cuts(CENTERS, np.full(2, KEEP), BOUNDS)]
    found = [b for b in bounds if b is not None]
    assert found, "the gap between the two discs is a cut"
    assert 0 < max(b.steps for b in found) <= optimum


# --- a closed form: a column through a one-lane gap in single file at top speed ----------

@pytest.mark.parametrize("m", [2, 3, 4, 5, 6])
def test_the_bound_never_exceeds_a_column_flying_straight_through_in_single_file(m):
    # the column flies rigidly X m along the gap's normal at s: every UAV flies its own
    # straight line at top speed, so the optimum is the straight-line bound, ⌈X / (s τ)⌉
    d, s, tau, keep = 1.5, 2.0, 0.2, 2.0
    centers, radii = _wall(0.0, 0.0, 0.5, keep, (-12.0, 12.0))
    bounds = np.array([[-12.0, 12.0], [-30.0, 30.0]])
    starts = np.array([[0.0, -4.0 - j * d] for j in range(m)])
    shift = 8.0 + (m - 1) * d
    targets = starts + np.array([0.0, shift])
    optimum = math.ceil(shift / (s * tau) - 1e-9)
    found = [cut_bound(c, starts, targets, np.arange(m), d, s, tau, 0.0)
             for c in find_cuts(centers, radii, bounds)]
    steps = max(b.steps for b in found if b is not None)
    assert steps <= optimum
    assert steps == optimum  # tight: the first crosser's x + y is its own straight line


def test_a_row_through_a_one_lane_gap_is_bounded_above_its_straight_lines():
    # six UAVs side by side must pass a 0.5 m band one at a time: more than any one's way
    d, s, tau, keep = 1.5, 2.0, 0.2, 2.0
    centers, radii = _wall(0.0, 0.0, 0.5, keep, (-12.0, 12.0))
    bounds = np.array([[-12.0, 12.0], [-30.0, 30.0]])
    starts = np.array([[(j - 2.5) * d, -10.0] for j in range(6)])
    targets = starts * [1.0, -1.0]
    alone = math.ceil(float(np.linalg.norm(starts[0] - [0.0, 0.0])) * 2 / (s * tau))
    found = [cut_bound(c, starts, targets, None, d, s, tau, 0.0)
             for c in find_cuts(centers, radii, bounds)]
    best = max((b for b in found if b is not None), key=lambda b: b.steps)
    assert best.lanes == 1 and best.crossers == 6
    assert best.steps > alone + 10


# --- flown runs -------------------------------------------------------------------------

GAP_SCENARIO = """
name = "gap"
[workspace]
bounds = [[0.0, 30.0], [0.0, 40.0]]
[swarm]
start = {{ kind = "grid", rows = {rows}, cols = {cols}, spacing = 2.5, center = [15.0, 10.0] }}
target = {{ kind = "grid", rows = {rows}, cols = {cols}, spacing = 2.5, center = [15.0, 30.0] }}
[run]
max_steps = 400
{obstacles}
"""


def _gap_scenario(rows: int, cols: int, centre: float, width: float):
    discs = []
    x = 1.0
    while x <= 29.0 + 1e-9:
        if abs(x - centre) >= width / 2 + 1.0:
            discs.append(f"[[obstacles]]\ncenter = [{x:.3f}, 20.0]\nradius = 1.0\n")
        x += 2.0
    return parse_scenario(GAP_SCENARIO.format(rows=rows, cols=cols,
                                              obstacles="\n".join(discs)))


@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.integers(1, 2), cols=st.integers(2, 3), centre=st.floats(10.0, 20.0),
       width=st.floats(4.5, 7.0))
def test_no_flown_successful_run_beats_the_bound(rows, cols, centre, width):
    result = run(_gap_scenario(rows, cols, centre, width), "eospp", seed=0,
                 budget=Budget(generations=5))
    m = compute_metrics(result)
    assert m.congestion_lower_bound > 0  # the wall is a cut every UAV must cross
    if m.success and m.safety_violations == 0 and m.workspace_violations == 0:
        assert m.steps >= m.lower_bound >= m.congestion_lower_bound


def _one_step(name: str, planner: str = "capt"):
    sc = builtin_scenario(name)
    return run(dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1)), planner,
               seed=0, budget=Budget(generations=1))


def test_the_summary_reports_both_bounds_and_the_larger():
    result = _one_step("doorway")
    s = result_summary(result)
    assert s["congestion_lower_bound"] == congestion_lower_bound(result) > 0
    assert s["lower_bound"] == max(s["congestion_lower_bound"], makespan_lower_bound(result))


def test_3d_has_no_cut():
    assert congestion_lower_bound(_one_step("3d-city", "eospp")) == 0
