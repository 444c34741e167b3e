"""GuidanceField: exact cost-to-go around discs, and no local minima for greedy descent."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eospp.problem.guidance import GraphBuild, GuidanceField
from eospp.problem.guidance_kernels import INSIDE_SLOPE

BOX = np.array([[0.0, 30.0], [0.0, 30.0]])
STEP = 0.4  # m, one planning step at s_max = 2 m/s, tau = 0.2 s
HEADINGS = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
UNIT = np.stack([np.cos(HEADINGS), np.sin(HEADINGS)], axis=1)  # (16, 2)


def around_one_disc(p: np.ndarray, q: np.ndarray, center: np.ndarray, radius: float) -> float:
    """Shortest path from p to q around one disc: tangent, arc, tangent (or straight)."""
    a, b = p - center, q - center
    da, db = np.hypot(*a), np.hypot(*b)
    angle = math.acos(np.clip(a @ b / (da * db), -1.0, 1.0))
    wrap = angle - math.acos(radius / da) - math.acos(radius / db)
    if wrap <= 0.0:
        return float(np.hypot(*(p - q)))
    return math.sqrt(da**2 - radius**2) + math.sqrt(db**2 - radius**2) + radius * wrap


def free_points(rng, n, centers, radii, box=BOX, margin=0.05):
    """n points uniform in the box and outside every disc (radii already inflated)."""
    out = np.empty((0, 2))
    while out.shape[0] < n:
        p = rng.uniform(box[:, 0] + margin, box[:, 1] - margin, size=(4 * n, 2))
        if len(radii):
            d = np.hypot(*(p[:, None, :] - centers[None, :, :]).transpose(2, 0, 1))
            p = p[(d > radii[None, :] + margin).all(axis=1)]
        out = np.concatenate([out, p])
    return out[:n]


def random_discs(rng, count, overlapping, box=BOX):
    """count discs of radius 0.5-2 m; apart by at least 0.5 m after inflation 1 m, unless
    overlapping."""
    centers, radii = [], []
    while len(centers) < count:
        c = rng.uniform(box[:, 0] + 2.0, box[:, 1] - 2.0)
        r = rng.uniform(0.5, 2.0)
        if not overlapping and any(np.hypot(*(c - c2)) < r + r2 + 2.5
                                   for c2, r2 in zip(centers, radii, strict=True)):
            continue
        centers.append(c)
        radii.append(r)
    return np.array(centers), np.array(radii)


def descend(field, starts, target_index, max_steps):
    """Greedy descent: each walker moves STEP along the best of 16 headings while that lowers
    its cost-to-go. Returns (steps to come within 0.5 m of the target, -1 if it stopped)."""
    targets = field.targets[target_index]
    pos = starts.copy()
    steps = np.full(len(pos), -1)
    live = np.arange(len(pos))
    for s in range(max_steps + 1):
        reached = np.hypot(*(pos[live] - targets[live]).T) <= 0.5
        steps[live[reached]] = s
        live = live[~reached]
        if live.size == 0 or s == max_steps:
            break
        here = field.cost_to_go_one(pos[live], target_index[live])
        cand = pos[live][:, None, :] + STEP * UNIT[None, :, :]
        cost = field.cost_to_go_one(cand.reshape(-1, 2),
                                    np.repeat(target_index[live], 16)).reshape(-1, 16)
        best = cost.argmin(axis=1)
        better = cost[np.arange(live.size), best] < here
        pos[live[better]] = cand[np.arange(live.size), best][better]
        live = live[better]  # a walker with no lower neighbour is stuck for good
    return steps


def assert_no_local_minima(centers, radii, inflation, seed, n=1000, box=BOX):
    rng = np.random.default_rng(seed)
    inflated = radii + inflation
    targets = free_points(rng, n, centers, inflated, box)
    starts = free_points(rng, n, centers, inflated, box)
    field = GuidanceField.build(targets, centers, radii, box, inflation)
    index = np.arange(n)
    start_cost = field.cost_to_go_one(starts, index)
    reachable = start_cost < field.unreachable
    assert reachable.mean() > 0.9
    limit = np.ceil(1.3 * start_cost / STEP) + 10
    steps = descend(field, starts[reachable], index[reachable], int(limit[reachable].max()))
    stuck = np.flatnonzero((steps < 0) | (steps > limit[reachable]))
    assert stuck.size == 0, f"{stuck.size} walkers stuck, e.g. from {starts[reachable][stuck[:3]]}"


def test_equals_euclidean_without_obstacles():
    rng = np.random.default_rng(0)
    targets = rng.uniform(0.0, 30.0, size=(7, 2))
    field = GuidanceField.build(targets, np.zeros((0, 2)), np.zeros(0), BOX, 1.0)
    pts = rng.uniform(0.0, 30.0, size=(5, 7, 2))
    np.testing.assert_allclose(field.cost_to_go(pts), np.hypot(*(pts - targets).transpose(2, 0, 1)),
                               rtol=1e-12, atol=1e-12)


def test_tangent_arc_tangent_around_one_disc():
    center, radius, inflation = np.array([15.0, 15.0]), 2.0, 1.0
    rng = np.random.default_rng(1)
    targets = free_points(rng, 50, center[None], np.array([radius + inflation]))
    pts = free_points(rng, 50, center[None], np.array([radius + inflation]))
    field = GuidanceField.build(targets, center[None], [radius], BOX, inflation)
    got = field.cost_to_go(pts)
    want = [around_one_disc(p, q, center, radius + inflation)
            for p, q in zip(pts, targets, strict=True)]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    # the classic symmetric case: opposite points at distance a from the centre
    a, big_r = 10.0, radius + inflation
    sym = GuidanceField.build([[15.0 + a, 15.0]], center[None], [radius], BOX, inflation)
    exact = 2.0 * math.sqrt(a * a - big_r**2) + big_r * (math.pi - 2.0 * math.acos(big_r / a))
    assert sym.cost_to_go(np.array([[5.0, 15.0]])) == pytest.approx([exact], rel=1e-12)


def test_symmetric_field_is_symmetric():
    # discs and target symmetric about x = 15; mirrored points have equal cost-to-go
    centers = np.array([[15.0, 15.0], [10.0, 20.0], [20.0, 20.0]])
    radii = np.array([2.0, 1.0, 1.0])
    field = GuidanceField.build([[15.0, 28.0]], centers, radii, BOX, 1.0)
    rng = np.random.default_rng(2)
    p = free_points(rng, 200, centers, radii + 1.0)
    mirror = p * [-1.0, 1.0] + [30.0, 0.0]
    np.testing.assert_allclose(field.cost_to_go(p[:, None, :]),
                               field.cost_to_go(mirror[:, None, :]), rtol=1e-9)


def test_lipschitz_and_above_straight_line_on_a_random_field():
    # a shortest-path length is >= the straight line and changes by at most the step
    rng = np.random.default_rng(3)
    centers, radii = random_discs(rng, 20, overlapping=True)
    targets = free_points(rng, 200, centers, radii + 1.0)
    field = GuidanceField.build(targets, centers, radii, BOX, 1.0)
    p = free_points(rng, 200, centers, radii + 1.0)
    cost = field.cost_to_go(p)
    ok = cost < field.unreachable
    assert np.all(cost[ok] >= np.hypot(*(p - targets).T)[ok] - 1e-9)
    near = p + 0.05 * UNIT[rng.integers(0, 16, 200)]
    d = np.hypot(*(near[:, None, :] - centers[None]).transpose(2, 0, 1))
    free = (d > radii + 1.0).all(axis=1) & ok
    assert np.all(np.abs(field.cost_to_go(near) - cost)[free] <= 0.05 + 1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_no_local_minima_on_random_separate_discs(seed):
    rng = np.random.default_rng(100 + seed)
    centers, radii = random_discs(rng, int(rng.integers(10, 31)), overlapping=False)
    assert_no_local_minima(centers, radii, 1.0, seed)


def test_no_local_minima_on_random_overlapping_discs():
    rng = np.random.default_rng(200)
    centers, radii = random_discs(rng, 30, overlapping=True)
    assert_no_local_minima(centers, radii, 1.0, 200)


def u_pocket():
    """Discs (r 1, inflated 2) in a U around (15, 15) opening downwards, towards the starts."""
    ang = np.linspace(0.0, math.pi, 9)
    centers = np.stack([15.0 + 6.0 * np.cos(ang), 15.0 + 6.0 * np.sin(ang)], axis=1)
    legs = np.array([[9.0, 12.0], [9.0, 9.0], [21.0, 12.0], [21.0, 9.0]])
    return np.concatenate([centers, legs]), np.ones(13)


def test_u_shaped_pocket_has_no_trap():
    centers, radii = u_pocket()
    target = np.array([[15.0, 27.0]])  # behind the U; the straight line leads into it
    field = GuidanceField.build(target, centers, radii, BOX, 1.0)
    inside_pocket = np.array([[15.0, 14.0], [13.0, 12.0], [17.0, 16.0]])
    cost = field.cost_to_go_one(inside_pocket, np.zeros(3, dtype=int))
    # out of the mouth (y ~ 8.5), round a leg and up the outside: far more than straight
    assert np.all(cost > np.hypot(*(inside_pocket - target).T) + 8.0)
    steps = descend(field, inside_pocket, np.zeros(3, dtype=int), 200)
    assert np.all(steps > 0)
    assert_no_local_minima(centers, radii, 1.0, 7, n=300)


def test_wall_with_a_gap():
    # overlapping discs (r 1, 1.5 m apart, inflated 1.5) across y = 15 with one gap at x = 20
    xs = np.concatenate([np.arange(0.0, 18.0, 1.5), np.arange(23.0, 31.0, 1.5)])
    centers = np.stack([xs, np.full(xs.size, 15.0)], axis=1)
    radii = np.ones(xs.size)
    field = GuidanceField.build([[5.0, 25.0]], centers, radii, BOX, 0.5)
    start = np.array([[5.0, 5.0]])
    # via the gap, round the right side of the last disc on the left (x = 16.5, R = 1.5):
    # tangent, arc the long way round (through the wall is shorter but blocked), tangent
    a, b, big_r = np.array([-11.5, -10.0]), np.array([-11.5, 10.0]), 1.5
    da = np.hypot(*a)
    between = math.acos(a @ b / (da * da))
    wrap = 2.0 * math.pi - between - 2.0 * math.acos(big_r / da)
    exact = 2.0 * math.sqrt(da**2 - big_r**2) + big_r * wrap
    assert field.cost_to_go(start)[0] == pytest.approx(exact, rel=1e-12)
    # the wall is no way through: tangents through neighbouring discs are not visible
    assert field.n_nodes > 0
    assert_no_local_minima(centers, radii, 0.5, 8, n=300)


def test_a_point_in_a_walls_margin_band_leaves_it_on_its_own_side():
    # the wall of test_wall_with_a_gap (cores r 1, inflated 1.5), target above it: a point
    # 1.3 m below a wall disc's centre is outside the core, inside the band; the ends of that
    # disc's free arcs above the wall are no exit (the way to them crosses the core)
    xs = np.concatenate([np.arange(0.0, 18.0, 1.5), np.arange(23.0, 31.0, 1.5)])
    centers = np.stack([xs, np.full(xs.size, 15.0)], axis=1)
    field = GuidanceField.build([[5.0, 25.0]], centers, np.ones(xs.size), BOX, 0.5)
    band, below = np.array([[10.5, 13.7]]), np.array([[10.5, 13.5]])  # 13.5: on the circle
    cost, heading = field.cost_and_direction(band)
    # out of the band radially (down), then round through the gap: the cost from the
    # circle below plus INSIDE_SLOPE per metre of depth, not the 15 m through the wall
    assert heading[0] == pytest.approx(-math.pi / 2, abs=1e-9)
    assert cost[0] == pytest.approx(field.cost_to_go(below)[0] + INSIDE_SLOPE * 0.2, rel=1e-9)


def test_point_inside_inflation_is_finite_and_leaves_the_disc():
    field = GuidanceField.build([[25.0, 15.0]], [[15.0, 15.0]], [2.0], BOX, 1.0)
    inside = np.array([[15.0, 15.0], [14.0, 15.5], [17.9, 15.0], [15.0, 17.5]])
    cost = field.cost_to_go_one(inside, np.zeros(4, dtype=int))
    assert np.all(np.isfinite(cost))
    # radial exit, charged INSIDE_SLOPE per metre of depth
    exit_point = np.array([[18.0, 15.0]])
    assert cost[2] == pytest.approx(field.cost_to_go(exit_point)[0] + INSIDE_SLOPE * 0.1)
    heading = field.direction(np.array([[17.9, 15.0]]))
    assert heading[0] == pytest.approx(0.0, abs=1e-12)
    # outside the box: finite and larger than at the nearest box point
    outside, edge = field.cost_to_go(np.array([[[31.0, 15.0]], [[30.0, 15.0]]]))[:, 0]
    assert outside > edge


def test_target_inside_inflation_is_reached():
    # the target lies 0.3 m inside the margin band of a disc (clearance is only d_obs)
    center, radius, inflation = np.array([15.0, 15.0]), 2.0, 1.5
    target = np.array([[15.0 + radius + inflation - 0.3, 15.0]])
    field = GuidanceField.build(target, center[None], [radius], BOX, inflation)
    assert field.cost_to_go(target)[0] == 0.0
    rng = np.random.default_rng(4)
    starts = free_points(rng, 300, center[None], np.array([radius + inflation]))
    cost = field.cost_to_go_one(starts, np.zeros(300, dtype=int))
    assert np.all(np.isfinite(cost)) and np.all(cost < field.unreachable)
    steps = descend(field, starts, np.zeros(300, dtype=int), 200)
    assert np.all(steps >= 0)



def test_a_point_of_the_margin_band_deeper_than_its_target_sees_it_straight():
    # scale-1000-obstacles at 1 generation: a UAV 2e-5 m deeper in the band than its target
    # was charged three times the band's depth and sent out along the radius, and back,
    # every other step. Within the target's own disc the cost is the straight distance, and
    # its heading points at the target, from either side of the target's circle.
    center, radius, inflation = np.array([15.0, 15.0]), 2.5, 0.5
    out = np.array([math.cos(1.31), math.sin(1.31)])
    target = center + (radius + inflation - 0.169) * out
    field = GuidanceField.build(target[None], center[None], [radius], BOX, inflation)
    side = np.array([-out[1], out[0]])
    points = np.array([target - 2e-5 * out, target - 0.05 * out, target + 0.05 * out,
                       target - 0.1 * out + 0.2 * side])
    cost, heading = field.cost_and_direction_one(points, np.zeros(len(points), dtype=int))
    straight = np.hypot(*(target - points).T)
    assert cost == pytest.approx(straight, rel=1e-9)
    toward = np.arctan2(*(target - points).T[::-1])
    assert np.allclose(np.angle(np.exp(1j * (heading - toward))), 0.0, atol=1e-9)
    # the straight way still never runs deeper than its deeper end: past the disc's centre
    # (a target on the far side of the band) the exits take over
    far = center - (radius + inflation - 0.1) * out
    assert field.cost_to_go(far[None])[0] > np.hypot(*(target - far)) + 1.0

def test_cost_to_go_agrees_with_cost_to_go_one_and_cost_matrix():
    rng = np.random.default_rng(5)
    centers, radii = random_discs(rng, 15, overlapping=True)
    targets = free_points(rng, 12, centers, radii + 1.0)
    field = GuidanceField.build(targets, centers, radii, BOX, 1.0, eager=False)
    pts = rng.uniform(-1.0, 31.0, size=(6, 12, 2))  # some inside discs, some outside the box
    batch = field.cost_to_go(pts)
    one = field.cost_to_go_one(pts.reshape(-1, 2), np.tile(np.arange(12), 6)).reshape(6, 12)
    np.testing.assert_array_equal(batch, one)
    matrix = field.cost_matrix(pts[0])
    np.testing.assert_allclose(np.diag(matrix), batch[0], rtol=1e-12)
    assert matrix.shape == (12, 12) and np.all(np.isfinite(matrix))
    eager = GuidanceField.build(targets, centers, radii, BOX, 1.0)
    np.testing.assert_array_equal(eager.cost_to_go(pts), batch)


def test_direction_points_along_a_descent():
    rng = np.random.default_rng(6)
    centers, radii = random_discs(rng, 20, overlapping=False)
    targets = free_points(rng, 300, centers, radii + 1.0)
    field = GuidanceField.build(targets, centers, radii, BOX, 1.0)
    p = free_points(rng, 300, centers, radii + 1.0)
    heading = field.direction(p)
    cost = field.cost_to_go(p)
    moved = field.cost_to_go(p + 0.01 * np.stack([np.cos(heading), np.sin(heading)], axis=1))
    far = np.hypot(*(p - targets).T) > 0.01
    # a small step along the first leg lowers the cost by (nearly) the step
    assert np.all(moved[far] < cost[far] - 0.0099)


def test_shapes_and_bad_input():
    field = GuidanceField.build([[1.0, 1.0], [2.0, 2.0]], [[15.0, 15.0]], [1.0], BOX, 1.0)
    assert field.cost_to_go(np.zeros((2, 2))).shape == (2,)
    assert field.cost_to_go(np.zeros((3, 4, 2, 2))).shape == (3, 4, 2)
    assert field.cost_to_go(np.zeros((0, 2, 2))).shape == (0, 2)
    assert field.cost_to_go_one(np.zeros((0, 2)), np.zeros(0, dtype=int)).shape == (0,)
    assert field.direction(np.zeros((2, 2))).shape == (2,)
    with pytest.raises(ValueError, match="points"):
        field.cost_to_go(np.zeros((5, 3, 2)))
    with pytest.raises(ValueError, match="target_index"):
        field.cost_to_go_one(np.zeros((2, 2)), np.array([0, 2]))
    with pytest.raises(ValueError, match="targets"):
        GuidanceField.build([[40.0, 1.0]], [[15.0, 15.0]], [1.0], BOX, 1.0)
    with pytest.raises(ValueError, match="radii"):
        GuidanceField.build([[1.0, 1.0]], [[15.0, 15.0]], [-1.0], BOX, 1.0)
    with pytest.raises(ValueError, match="inflation"):
        GuidanceField.build([[1.0, 1.0]], [[15.0, 15.0]], [1.0], BOX, float("nan"))


def test_changed_ignores_order_and_sees_a_new_obstacle():
    centers, radii = np.array([[10.0, 10.0], [20.0, 20.0]]), np.array([1.0, 2.0])
    field = GuidanceField.build([[1.0, 1.0]], centers, radii, BOX, 1.0)
    assert not field.changed(centers[::-1], radii[::-1])
    assert field.changed(np.vstack([centers, [[5.0, 5.0]]]), np.append(radii, 1.0))
    assert field.changed(centers, radii + np.array([0.0, 0.1]))


def test_a_field_built_like_another_shares_its_graph_and_answers_as_one_built_afresh():
    rng = np.random.default_rng(5)
    centers, radii = random_discs(rng, 12, overlapping=True)
    targets = free_points(rng, 6, centers, radii + 0.5)
    points = free_points(rng, 200, centers, radii + 0.5)
    index = rng.integers(0, 6, size=200)
    first = GuidanceField.build(targets, centers, radii, BOX, inflation=0.5, eager=False)
    first.cost_to_go_one(points, index)  # solves the targets it needs, lazily
    order = rng.permutation(6)
    fresh = GuidanceField.build(targets[order], centers, radii, BOX, inflation=0.5,
                                eager=False)
    like = GuidanceField.build(targets[order], centers, radii, BOX, inflation=0.5,
                               eager=False, like=first)
    assert like.n_solved == first.n_solved > 0  # the shared targets' distances taken over
    assert like.shares_graph(centers, radii, BOX, 0.5)
    assert np.array_equal(like.cost_matrix(points), fresh.cost_matrix(points))
    other = GuidanceField.build(targets, centers, radii + 0.1, BOX, inflation=0.5,
                                eager=False, like=first)
    assert other.n_solved == 0 and not other.shares_graph(centers, radii, BOX, 0.5)


def test_solving_some_targets_gives_the_values_a_lazy_query_computes():
    rng = np.random.default_rng(6)
    centers, radii = random_discs(rng, 10, overlapping=False)
    targets = free_points(rng, 5, centers, radii + 1.0)
    points = free_points(rng, 100, centers, radii + 1.0)
    lazy = GuidanceField.build(targets, centers, radii, BOX, inflation=1.0, eager=False)
    some = GuidanceField.build(targets, centers, radii, BOX, inflation=1.0, eager=False)
    some.solve([1, 3])
    assert list(some.unsolved()) == [0, 2, 4]
    assert np.array_equal(some.cost_matrix(points), lazy.cost_matrix(points))


def test_a_graph_built_in_slices_is_the_one_go_graph_bit_for_bit():
    rng = np.random.default_rng(7)
    centers, radii = random_discs(rng, 14, overlapping=True)
    targets = free_points(rng, 6, centers, radii + 0.5)
    points = free_points(rng, 200, centers, radii + 0.5)
    whole = GuidanceField.build(targets, centers, radii, BOX, inflation=0.5, eager=False)
    graph = GraphBuild(centers, radii, BOX, 0.5)
    slices = 0
    while not graph.advance(7):  # 7 bitangent candidates at a time
        slices += 1
        assert 0 < graph.remaining < graph.units
        with pytest.raises(ValueError, match="units to go"):
            graph.result()
    assert slices > 10
    sliced = GuidanceField.build(targets, centers, radii, BOX, inflation=0.5, eager=False,
                                 graph=graph)
    for mine, theirs in zip(sliced._geom, whole._geom, strict=True):
        assert np.array_equal(mine, theirs)
    assert np.array_equal(sliced.cost_matrix(points), whole.cost_matrix(points))
    with pytest.raises(ValueError, match="graph: built on other obstacles"):
        GuidanceField.build(targets, centers, radii + 0.1, BOX, inflation=0.5, graph=graph)
