"""Filling tight target formations (issue 11): expand, then contract together. Counted
budgets, so every run here is deterministic for its seed."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.filling import (
    CONTRACT,
    EXPAND,
    FORMED,
    ORDERED,
    PATIENCE,
    STUCK,
    Filling,
    FillState,
    clusters,
    flies_in,
    in_order,
    keeps_order,
    stuck,
    tight_gap,
)
from eospp.planners.schedule import SetupSchedule
from eospp.planners.stages.assign import Assign, AssignState
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics
from eospp.scenario.reader import parse_scenario
from eospp.world.loop import run
from eospp.world.registry import make_planner

TIGHT_GRID = """
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0]]
[swarm]
start = { kind = "line", count = 9, spacing = 2.0, center = [20.0, 8.0] }
target = { kind = "grid", rows = 3, cols = 3, spacing = 2.0, center = [20.0, 28.0] }
[run]
max_steps = 250
arrival_tolerance = 0.25
"""


def grid(spacing: float, center=(20.0, 28.0)) -> np.ndarray:
    offsets = spacing * np.array([[c - 1.0, r - 1.0] for r in range(3) for c in range(3)])
    return np.asarray(center) + offsets


def problem(targets: np.ndarray, positions: np.ndarray | None = None, bounds=None,
            obstacles=None) -> StepProblem:
    targets = np.asarray(targets, dtype=float)
    # by default the block starts 20 m away turned half round (its lines all cross at the
    # middle), so it cannot fly straight in and expands
    positions = targets[::-1] - np.array([0.0, 20.0]) if positions is None else positions
    centers = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, dtype=float)
    return StepProblem.build(
        positions, targets, speed_levels=np.array([0.0, 0.75, 1.5, 2.0]), tau=0.2,
        d_uav=1.5, bounds=np.array([[0.0, 40.0], [0.0, 40.0]] if bounds is None else bounds),
        obstacle_centers=centers, obstacle_radii=np.full(len(centers), 1.0),
        obstacle_velocities=np.zeros((len(centers), 2)),
        obstacle_clearance=np.full(len(centers), 1.0))


def test_a_tight_grid_approached_from_one_side_is_filled_without_a_violation():
    # Without the filling (Filling.step passing the targets through) this run times out
    # after 250 steps with UAV 3 4.6 m from its point, hemmed in by settled neighbours 2 m
    # apart (seed 1 likewise, 6.8 m); with it, it arrives in 85 steps.
    sc = parse_scenario(TIGHT_GRID, default_name="tight", source="tight.toml")
    result = run(sc, "eospp", seed=0, budget=Budget(generations=10))
    metrics = compute_metrics(result)
    assert result.outcome == "success"
    assert metrics.safety_violations == 0
    assert np.nanmin(result.min_separation) >= 1.5


def test_a_loose_formation_passes_through_unchanged():
    filling, state = Filling(), FillState()
    pb = problem(grid(tight_gap(1.5)))
    for _ in range(3):
        targets, formation, state = filling.step(pb, state)
        assert targets is pb.targets and formation is None
    assert clusters(pb) == []


def contract(state: FillState, real: np.ndarray, targets: np.ndarray, **where) -> set[int]:
    """Step the filling from `state` with the UAVs sitting exactly on the points they are
    given, checking that no pair of points ever comes closer than at the real targets; the
    phases seen."""
    (cluster,) = state.clusters
    least = pdist(real)
    seen = set()
    for _ in range(400):
        targets, formation, state = Filling().step(problem(real, positions=targets, **where),
                                                   state)
        (cluster,) = state.clusters
        seen.add(cluster.phase)
        assert np.all(pdist(targets) >= least - 1e-9)
        if cluster.phase == FORMED:
            break
    assert formation is not None and formation.all()
    np.testing.assert_allclose(targets, real)
    return seen


def test_a_tight_cluster_expands_contracts_homothetically_and_ends_on_its_targets():
    real = grid(2.0)
    pb = problem(real)
    targets, formation, state = Filling().step(pb, FillState())
    (cluster,) = state.clusters
    assert cluster.phase == EXPAND and formation is None
    assert pdist(targets).min() >= 2.0 * (1.5 + 0.5 * pb.delta)  # room between two discs
    # scaled about the centroid
    np.testing.assert_allclose(targets.mean(axis=0), real.mean(axis=0))
    np.testing.assert_allclose(pdist(targets) / pdist(real), pdist(targets)[0] / pdist(real)[0])
    assert contract(state, real, targets) >= {CONTRACT, FORMED}


def test_a_cluster_boxed_in_across_is_lined_up_along_the_free_axis():
    # a corridor: a 6 m band after clearance around a 2 x 3 block of 2 m gaps, as in the
    # `corridor` scenario; scaled, it does not fit across, so it is lined up along x with a
    # shear, every two points 5 m apart along it, and contracts without any pair closing in
    real = np.array([[19.0, 18.0], [21.0, 18.0], [19.0, 20.0], [21.0, 20.0],
                     [19.0, 22.0], [21.0, 22.0]])
    band = {"bounds": [[0.0, 40.0], [16.5, 23.5]]}
    targets, _, state = Filling().step(problem(real, **band), FillState())
    np.testing.assert_allclose(targets[:, 1], real[:, 1])  # across: unchanged
    along = np.sort(targets[:, 0])
    assert np.diff(along).min() >= 5.0 - 1e-9
    assert contract(state, real, targets, **band) >= {CONTRACT, FORMED}


def test_expanded_points_keep_off_walls_and_obstacles_or_the_cluster_is_left_alone():
    # two tight groups far apart: two clusters, each about its own centroid
    left, right = grid(2.0, (8.0, 20.0)), grid(2.0, (32.0, 20.0))
    found = clusters(problem(np.vstack([left, right])))
    assert len(found) == 2
    np.testing.assert_allclose(sorted(c.expanded.mean(axis=0)[0] for c in found), [8.0, 32.0])
    # against a workspace edge the scale is limited so the points keep d_uav inside
    (c,) = clusters(problem(grid(2.0, (6.0, 20.0))))
    assert c.expanded[:, 0].min() >= 1.5 and pdist(c.expanded).min() < 5.0
    # boxed in on every side, by a square that fits no expansion: left alone
    box = problem(grid(2.0, (20.0, 20.0)), bounds=[[16.5, 23.5], [16.5, 23.5]])
    assert clusters(box) == []
    # an obstacle just outside the formation: the expanded points avoid its clearance
    pb = problem(grid(2.0), obstacles=[[20.0, 35.0]])
    (c,) = clusters(pb)
    assert pdist(c.expanded).min() < 5.0
    assert np.hypot(*(c.expanded - [20.0, 35.0]).T).min() >= 2.0 + 0.5 * pb.delta


def test_a_3d_block_of_2_d_uav_is_tight_and_expands_off_the_buildings():
    # 3d-city's target block (3 x 3 x 3, 3 m = 2 d_uav): its centre is enclosed behind the
    # face centres, so in 3D the block is filled (expanded to the spread, off a building's
    # clearance), where a 2D grid of the same gap is not (tests above).
    k = np.arange(3) * 3.0
    block = np.array([[x, y, z] for z in k for y in k for x in k]) + np.array([40.0, 40.0, 12.0])
    start = block - [30.0, 30.0, 0.0]
    pb = StepProblem.build(start, block, speed_levels=np.array([0, .75, 1.5, 2.]), tau=0.2,
                           d_uav=1.5, bounds=np.array([[0, 80.0], [0, 80.0], [0, 30.0]]),
                           cylinder_centers=[[52.0, 43.0]], cylinder_radii=[3.0],
                           cylinder_z=[[0.0, 25.0]], cylinder_clearance=1.0)
    assert tight_gap(1.5, 3) > 3.0 >= tight_gap(1.5, 2)
    found = clusters(pb)
    assert len(found) == 1 and len(found[0].members) == 27
    points = found[0].expanded
    assert pdist(points).min() >= tight_gap(1.5, 3) - 1e-9
    rho = np.hypot(points[:, 0] - 52.0, points[:, 1] - 43.0)
    assert rho.min() >= 3.0 + 1.0 + 0.5 * pb.delta - 1e-9  # off the building, clearance, δ/2


def _deep_first() -> tuple[np.ndarray, np.ndarray]:
    """A 3 x 3 block of 2 m gaps (`grid`) and its UAVs in a column from the south, 3 m
    apart, the far row's first: the targets (9, 2) m and the positions (9, 2) m."""
    real = grid(2.0)
    deep_first = real.copy()
    deep_first[:, 1] -= 20.0 + 3.0 * (8 - np.arange(9))
    return real, deep_first


def _grid_problem(side: int, spacing: float, rotation: float) -> StepProblem:
    """side² UAVs on a 2 m grid, their targets on a rotated grid (spacing m, rotation rad)."""
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) - side / 2
    turn = np.array([[np.cos(rotation), -np.sin(rotation)],
                     [np.sin(rotation), np.cos(rotation)]])
    middle = 4.0 * side
    return StepProblem.build(
        2.0 * g + middle, spacing * g @ turn.T + middle, speed_levels=np.array([0.0, 2.0]),
        tau=0.2, d_uav=1.5, bounds=np.array([[0.0, 8.0 * side], [0.0, 8.0 * side]]),
        obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
        obstacle_velocities=np.zeros((0, 2)), max_pairs=10 ** 9)


def test_a_grid_at_twice_d_uav_but_for_rounding_is_not_tight():
    # a rotated grid at 2 d_uav = 3 m has gaps 1e-15 m below 3 m by rounding: they were
    # clusters of 2-4 points that could neither scale nor line up, each tried some
    # thousand times (20 x 20 of them: 1.2 s; 40 x 40: 6.9 s; 100 x 100: minutes)
    pb = _grid_problem(20, 3.0 - 1e-12, np.radians(30.0))
    gaps = pdist(pb.targets)
    assert gaps.min() < 3.0
    assert clusters(pb) == []


def test_ten_thousand_tight_targets_are_one_cluster_found_without_an_n_by_n_matrix():
    import tracemalloc

    pb = _grid_problem(100, 2.9, np.radians(30.0))  # 10,000 targets, every gap tight
    tracemalloc.start()
    try:
        found = clusters(pb)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(found) == 1 and len(found[0].members) == 10_000
    assert peak < 50e6  # bytes: one 10,000 x 10,000 distance matrix is 800 MB
    nearest, _ = cKDTree(found[0].expanded).query(found[0].expanded, k=2)
    assert nearest[:, 1].min() >= tight_gap(1.5)


def test_a_step_in_a_drifting_frame_keeps_its_filling_as_the_drift_estimate_moves():
    """A 3D step posed in the drifting frame has the world's targets less τ ŵ, and ŵ is
    a new estimate every step (on PyFlyt a few 1e-4 m/s even in calm air): with the
    shift handed over, the cluster found at the first step expands, contracts and ends on
    the frame's targets; keyed on the shifted targets it was found afresh every step and
    never left its expansion (PyFlyt's 3 x 3 square at 7 m stalled for 400 steps)."""
    k = np.arange(3) * 3.0
    block = np.array([[x, y, z] for z in k for y in k for x in k]) + np.array([40.0, 40.0, 12.0])
    rng = np.random.default_rng(0)

    def frame(positions: np.ndarray, shift: np.ndarray) -> StepProblem:
        return StepProblem.build(positions, block - shift,
                                 speed_levels=np.array([0, .75, 1.5, 2.]), tau=0.2,
                                 d_uav=1.5, bounds=np.array([[0, 80.0], [0, 80.0], [0, 30.0]]))

    filling, state = Filling(), FillState()
    shift = rng.normal(0.0, 1e-4, 3)
    # from 30 m off turned half round (every line crosses the middle): it cannot fly in
    targets, _, state = filling.step(frame(block[::-1] - [30.0, 30.0, 0.0], shift), state,
                                     shift=shift)
    (cluster,) = state.clusters
    assert cluster.phase == EXPAND and not np.allclose(targets, block - shift)
    seen = set()
    for _ in range(400):
        on = targets + shift  # every UAV on its point, in the world
        shift = rng.normal(0.0, 1e-4, 3)
        targets, _, state = filling.step(frame(on, shift), state, shift=shift)
        (now,) = state.clusters
        # the same cluster, not found afresh (afresh, its points would be the new frame's)
        assert np.array_equal(now.expanded, cluster.expanded)
        seen.add(now.phase)
        if now.phase == FORMED:
            break
    assert seen >= {CONTRACT, FORMED}
    np.testing.assert_allclose(targets, block - shift)


BLOCK_FLIES_IN = """
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0]]
[swarm]
start = { kind = "grid", rows = 3, cols = 3, spacing = 2.5, center = [30.0, 8.0] }
target = { kind = "grid", rows = 3, cols = 3, spacing = 2.5, center = [30.0, 52.0] }
[run]
max_steps = 400
arrival_tolerance = 0.25
"""


def test_a_block_whose_straight_lines_keep_apart_flies_in_without_expanding():
    real = grid(2.0)
    start = real - np.array([0.0, 20.0])
    assert flies_in(problem(real, positions=start), np.arange(9))
    assert not flies_in(problem(real), np.arange(9))  # turned half round: the lines cross
    # a disc on the way of the middle column: its clearance is across the lines
    assert not flies_in(problem(real, positions=start, obstacles=[[20.0, 18.0]]), np.arange(9))
    # a disc crossing the way as the block passes (held at its velocity, it is at the
    # middle column's line when the block is): the schedule would jam behind it
    crossing = problem(real, positions=start, obstacles=[[10.0, 18.0]])
    crossing = dataclasses.replace(crossing, obstacle_velocities=np.array([[2.0, 0.0]]))
    assert not flies_in(crossing, np.arange(9))
    # a column strung out: its ways are not about as long as each other
    column = real.copy()
    column[:, 1] -= 20.0 + 3.0 * np.arange(9)
    assert not flies_in(problem(real, positions=column), np.arange(9))
    targets, formation, state = Filling().step(problem(real, positions=start), FillState())
    (cluster,) = state.clusters
    assert cluster.phase == CONTRACT and cluster.rate == 1.0
    # each UAV's first point is on its straight line, the farthest s_max tau along it
    np.testing.assert_allclose(targets, start + (0.4 / 20.0) * (real - start))
    assert formation is not None and formation.all()


def test_a_tight_block_translated_arrives_in_the_makespan_bound():
    # Expanded first (the block flew to a 5 m grid round its targets, then contracted), the
    # same flight took 131 steps against a bound of 110.
    sc = parse_scenario(BLOCK_FLIES_IN, default_name="block", source="block.toml")
    result = run(sc, "eospp", seed=0, budget=Budget(generations=10))
    metrics = compute_metrics(result)
    assert result.outcome == "success" and metrics.safety_violations == 0
    assert metrics.steps <= metrics.makespan_lower_bound + 1


def test_a_column_strung_out_deepest_first_fills_in_order_and_the_reverse_does_not():
    # a 3 x 3 block of 2 m gaps approached from the south in a column: the UAVs of the far
    # row first, then the middle, then the near one, none has to pass between two settled
    # neighbours, so the cluster flies to its real targets without expanding
    real, deep_first = _deep_first()
    # an obstacle across the straight lines, so that the block cannot fly straight in
    wall = {"obstacles": [[14.0, 12.0]]}
    pb = problem(real, positions=deep_first, **wall)
    assert in_order(pb, np.arange(9)) and not flies_in(pb, np.arange(9))
    targets, formation, state = Filling().step(pb, FillState())
    (cluster,) = state.clusters
    assert cluster.phase == ORDERED and formation is None
    np.testing.assert_array_equal(targets, real)
    # the near row first: it would settle across the ways of the far rows
    near_first = real.copy()
    near_first[:, 1] -= 20.0 + 3.0 * np.arange(9)
    assert not in_order(problem(real, positions=near_first, **wall), np.arange(9))
    (cluster,) = Filling().step(problem(real, positions=near_first, **wall),
                                FillState())[2].clusters
    assert cluster.phase == EXPAND
    # a line abreast (`TIGHT_GRID`): no UAV is ahead of another, the order is the flight's
    abreast = np.column_stack([12.0 + 2.0 * np.arange(9), np.full(9, 8.0)])
    assert not in_order(problem(real, positions=abreast), np.arange(9))


def test_a_cluster_filling_in_order_that_makes_no_progress_expands_after_patience():
    real, deep_first = _deep_first()
    pb = problem(real, positions=deep_first, obstacles=[[14.0, 12.0]])
    state = FillState()
    phases = []
    for _ in range(PATIENCE + 2):  # the UAVs never move
        targets, _, state = Filling().step(pb, state)
        phases.append(state.clusters[0].phase)
    assert phases[:PATIENCE] == [ORDERED] * PATIENCE
    assert phases[-1] == EXPAND and not np.allclose(targets, real)


def test_a_cluster_that_arrived_in_order_stays_on_its_targets():
    # on its targets, a cluster's summed distance cannot drop any more: it must not count
    # as a stall and expand (it pulled arrived UAVs 3 m back out after PATIENCE steps)
    real, deep_first = _deep_first()
    wall = {"obstacles": [[14.0, 12.0]]}
    state = Filling().step(problem(real, positions=deep_first, **wall), FillState())[2]
    assert state.clusters[0].phase == ORDERED
    arrived = problem(real, positions=real.copy(), **wall)
    for _ in range(PATIENCE + 5):
        targets, _, state = Filling().step(arrived, state)
        assert state.clusters[0].phase == ORDERED
        np.testing.assert_array_equal(targets, real)



def test_a_swap_that_puts_a_cluster_filling_in_order_out_of_order_is_refused():
    real, deep_first = _deep_first()
    pb = problem(real, positions=deep_first, obstacles=[[14.0, 12.0]])
    _, _, state = Filling().step(pb, FillState())
    assert state.clusters[0].phase == ORDERED
    # UAV 0 (the rearmost, for the near row) and UAV 8 (the front, for the far row) swap
    swapped = real.copy()
    swapped[[0, 8]] = real[[8, 0]]
    assert not keeps_order(state, deep_first, swapped, 1.5)
    # a swap within a row keeps the order; so does the assignment as it is
    level = real.copy()
    level[[6, 7]] = real[[7, 6]]
    assert keeps_order(state, deep_first, level, 1.5)
    assert keeps_order(state, deep_first, real, 1.5)
    # an expanding cluster has no order to keep
    near_first = real.copy()
    near_first[:, 1] -= 20.0 + 3.0 * np.arange(9)
    _, _, expanding = Filling().step(problem(real, positions=near_first, obstacles=[[14.0, 12.0]]),
                                     FillState())
    assert expanding.clusters[0].phase == EXPAND
    assert keeps_order(expanding, near_first, swapped, 1.5)


def test_a_swap_in_a_cluster_filling_in_order_swaps_the_expanded_points_too():
    # each target's expanded point stays the one made for it, whoever holds it: kept by
    # UAV, zigzag-2 in the wind (four UAVs swapped in the queue under its second wall)
    # expanded with two pairs' points crossed, and contracting they had to pass each other:
    # 612 steps, 182 of them waiting on the lag, against 417
    real, deep_first = _deep_first()
    pb = problem(real, positions=deep_first, obstacles=[[14.0, 12.0]])
    _, _, state = Filling().step(pb, FillState())
    assert state.clusters[0].phase == ORDERED
    made_for = {tuple(t): tuple(e) for t, e in zip(real[state.clusters[0].members],
                                                    state.clusters[0].expanded, strict=True)}
    swapped = real.copy()
    swapped[[6, 7]] = real[[7, 6]]  # within a row: the order holds
    assert keeps_order(state, deep_first, swapped, 1.5)
    _, _, after = Filling().step(problem(swapped, positions=deep_first,
                                         obstacles=[[14.0, 12.0]]), state)
    cluster = after.clusters[0]
    assert cluster.phase == ORDERED  # the state carried over, not found afresh
    for t, e in zip(swapped[cluster.members], cluster.expanded, strict=True):
        assert made_for[tuple(t)] == tuple(e)
    assert not np.array_equal(cluster.expanded, state.clusters[0].expanded)


def test_a_swap_that_frees_two_uavs_each_on_the_other_s_target_is_kept():
    # late in the filling, the cluster settled but for two UAVs that came in each near the
    # other's target, in the pocket of their settled neighbours: neither can pass the
    # other. From there the cluster is in no order (its UAVs are about their targets), so
    # a swap cannot put it out of order: refused, the two held until the patience ran out
    # and the cluster expanded late (doorway seed 2: 248 steps, 190 expanded from the
    # start; zigzag-1: 468, against 401)
    real, deep_first = _deep_first()
    pb = problem(real, positions=deep_first, obstacles=[[14.0, 12.0]])
    _, _, state = Filling().step(pb, FillState())
    assert state.clusters[0].phase == ORDERED
    late = real.copy()
    late[3], late[1] = real[1] + [0.3, 0.2], real[3] + [0.2, 0.3]  # 1 on 3's, 3 on 1's
    swapped = real.copy()
    swapped[[1, 3]] = real[[3, 1]]
    assert keeps_order(state, late, swapped, 1.5)
    # from where the cluster came in order, a swap that breaks it is still refused
    broken = real.copy()
    broken[[0, 8]] = real[[8, 0]]
    assert not keeps_order(state, deep_first, broken, 1.5)


def test_a_cluster_filling_in_order_without_progress_releases_its_uavs_swaps():
    # the two in each other's way at doorway seed 2 were UAV 2, which had swapped at step
    # 59 and so kept its target, and UAV 10: no swap could free them
    real, deep_first = _deep_first()
    pb = problem(real, positions=deep_first, obstacles=[[14.0, 12.0]])
    state = Filling().step(pb, FillState())[2]
    released = []
    late = real.copy()
    late[3], late[1] = real[1] + [0.3, 0.2], real[3] + [0.2, 0.3]  # 1 on 3's, 3 on 1's
    settled = problem(real, positions=late, obstacles=[[14.0, 12.0]])
    state = Filling().step(settled, state)[2]  # the way in flown: progress
    for _ in range(STUCK + 1):  # the UAVs no longer move
        released.append(stuck(state, late, 1.5))
        state = Filling().step(settled, state)[2]
    assert all(r is None for r in released[:STUCK])
    assert released[STUCK] is not None and released[STUCK].all()
    assert stuck(state, late[:8], 1.5) is None  # a state for other UAVs releases no one
    # a queue stuck in flight (a way in left) is left to the patience: released under
    # zigzag-2's last wall, a 4-cycle of swaps made it 595 steps against 406
    assert stuck(state, deep_first, 1.5) is None


def test_a_swap_within_a_cluster_filling_in_order_keeps_it_in_order():
    # found afresh from UAVs about their targets, the cluster had no way in and expanded:
    # the swap that freed doorway seed 2's last two UAVs sent the 23 settled ones out
    real, deep_first = _deep_first()
    wall = {"obstacles": [[14.0, 12.0]]}
    state = Filling().step(problem(real, positions=deep_first, **wall), FillState())[2]
    late = real.copy()
    late[3], late[1] = real[1] + [0.3, 0.2], real[3] + [0.2, 0.3]
    swapped = real.copy()
    swapped[[1, 3]] = real[[3, 1]]
    targets, formation, after = Filling().step(problem(swapped, positions=late, **wall), state)
    (cluster,) = after.clusters
    assert cluster.phase == ORDERED and formation is None
    np.testing.assert_array_equal(targets, swapped)
    # a swap with a UAV outside the cluster is a new target set, found afresh
    outside = np.vstack([real, [[35.0, 35.0]]])
    far = np.vstack([deep_first, [[35.0, 5.0]]])
    state = Filling().step(problem(outside, positions=far, **wall), FillState())[2]
    assert state.clusters[0].phase == ORDERED
    mixed = outside.copy()
    mixed[[0, 9]] = outside[[9, 0]]
    (cluster,) = Filling().step(problem(mixed, positions=far, **wall), state)[2].clusters
    assert sorted(cluster.members.tolist()) == list(range(1, 10))


def test_a_released_uav_swaps_again():
    # UAV 0 and UAV 1 exchange targets (20 m and 2 m ways become 11 m each), then fly
    # each to the other's first target: swapping back is kept from them, but released
    def obs(positions, targets):
        return Observation(step=0, positions=np.array(positions, dtype=float),
                           targets=np.array(targets, dtype=float),
                           obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                           obstacle_velocities=np.zeros((0, 2)),
                           obstacle_clearance=np.zeros(0), limits=Limits(),
                           bounds=np.array([[-50.0, 50.0], [-50.0, 50.0]]), reassign=True)

    def step(observation, state, released=None):
        schedule = SetupSchedule(Budget(generations=1), {"swaps": 0.0, "resolve": 0.0})
        return Assign().step(observation, state, Deadline.never(), schedule, 0.5, None,
                             None, released)

    order, state = step(obs([[0.0, 0.0], [10.0, 10.0]], [[20.0, 0.0], [10.0, 12.0]]),
                        AssignState())
    assert order.tolist() == [1, 0]
    later = obs([[20.0, 1.0], [10.0, 11.0]], [[10.0, 12.0], [20.0, 0.0]])
    assert step(later, state)[0] is None
    assert step(later, state, np.array([True, True]))[0].tolist() == [1, 0]

DOOR = """
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0]]
[swarm]
start = { kind = "grid", rows = 3, cols = 3, spacing = 2.5, center = [20.0, 8.0] }
target = { kind = "grid", rows = 3, cols = 3, spacing = 2.5, center = [20.0, 32.0] }
[run]
max_steps = 200
arrival_tolerance = 0.25
""" + "".join(f"[[obstacles]]\ncenter = [{x}, 20.0]\nradius = 1.0\n"
              for x in (1.0, 2.5, 4.0, 5.5, 7.0, 8.5, 10.0, 11.5, 13.0, 14.5, 16.0,
                        24.0, 25.5, 27.0, 28.5, 30.0, 31.5, 33.0, 34.5, 36.0, 37.5, 39.0))


def test_a_block_through_a_door_to_a_tight_grid_fills_in_order_near_its_bound():
    # a 3 x 3 block queues through a 4 m band (after clearance) to a 2.5 m grid, the rows
    # nearest the door first to the far row: expanded and contracted (and the ES's answer
    # unpolished) it took 84 steps against a bound of 60; in order and polished, 62
    sc = parse_scenario(DOOR, default_name="door", source="door.toml")
    result = run(sc, "eospp", seed=0, budget=Budget(generations=20))
    metrics = compute_metrics(result)
    assert result.outcome == "success" and metrics.safety_violations == 0
    assert metrics.steps <= 75


def test_among_moving_obstacles_a_cluster_does_not_fill_in_order():
    # the queue meets a crossing disc strung out, and the way out leaves the other UAVs
    # out: crowd-14 filled in order kept 0.680 m of d_obs = 1 m, expanded 1.0 m
    real, deep_first = _deep_first()
    still = problem(real, positions=deep_first, obstacles=[[14.0, 12.0]])
    assert in_order(still, np.arange(9))
    rolling = dataclasses.replace(still, obstacle_velocities=np.array([[0.8, 0.0]]))
    assert not in_order(rolling, np.arange(9))
    (cluster,) = Filling().step(rolling, FillState())[2].clusters
    assert cluster.phase == EXPAND


QUEUE = """
[workspace]
bounds = [[0.0, 40.0], [0.0, 60.0]]
[swarm]
assignment = "auto"
start = { kind = "line", count = 3, spacing = 2.0, center = [20.0, 8.0] }
target = { kind = "line", count = 3, spacing = 2.0, center = [20.0, 48.0] }
"""


def test_a_refused_swap_locks_no_uav_and_is_taken_once_the_order_allows_it():
    # two shallow targets side by side and a deep one behind them; UAV 0 comes in ahead
    # and to the left, UAVs 1 and 2 behind it: in order as assigned. The swap pass would
    # hand UAV 1 the deep target (shorter for the pair's longer way) with UAV 0 still
    # ahead of it, out of order: refused. Refused, it locks no UAV: UAVs 1 and 2 keep
    # their targets and stay free to swap (a lock lasts until the target set changes).
    sc = parse_scenario(QUEUE, default_name="queue", source="queue.toml")
    targets = np.array([[19.0, 48.0], [21.0, 48.0], [20.0, 50.0]])
    positions = np.array([[11.0, 43.0], [19.0, 41.0], [28.0, 40.0]])
    obs = Observation(step=0, positions=positions, targets=targets,
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=[],
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=[],
                      limits=sc.limits, bounds=sc.bounds, reassign=True)
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=5))
    stages = planner.stages
    _, _, stages.fill_state = Filling().step(planner.problem(obs), FillState())
    assert stages.fill_state.clusters[0].phase == ORDERED
    proposed, _ = stages.assigner.step(obs, AssignState(), Deadline.never(), stages.schedule,
                                       0.5 * stages.settings.delta, None)
    np.testing.assert_array_equal(proposed, [0, 2, 1])
    assert not keeps_order(stages.fill_state, positions, targets[proposed], sc.limits.d_uav)
    assert stages.reassign(obs) is None
    assert stages.assign_state.kept is None or not stages.assign_state.kept.any()
    # the cluster no longer fills in order (it expanded): the same swap is taken now
    stages.fill_state = FillState()
    np.testing.assert_array_equal(stages.reassign(obs), [0, 2, 1])
