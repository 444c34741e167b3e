"""Over or around: the default planner flies over buildings lower than its ceiling where
that is sooner than going round them, and round the ones it cannot clear."""

from __future__ import annotations

import numpy as np

from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.guided import GuidedPlanner
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.guide import Guidance, GuideState
from eospp.results.metrics import compute_metrics
from eospp.scenario import parse_scenario
from eospp.world.loop import run

LIMITS = Limits(max_vertical_speed=1.0)
BOUNDS = [[0.0, 24.0], [0.0, 30.0], [0.0, 16.0]]
WALL_X = [0.0, 3.8, 7.6, 11.4, 15.2, 19.0, 22.8]  # m, radius 2: touching, edge to edge
CROSSING = 1.0 + 0.5  # m over a top: the clearance and the field's inflation (delta / 2)


def wall_toml(height: float) -> str:
    """A wall of buildings `height` m high across the whole width under a 16 m ceiling:
    no way round it in the box."""
    wall = "".join(f'[[obstacles]]\nkind = "cylinder"\ncenter = [{x}, 15.0]\nradius = 2.0\n'
                   f"z = [0.0, {height}]\n" for x in WALL_X)
    return f"""
name = "small-wall-over"
[workspace]
bounds = {BOUNDS}
[swarm]
start = {{ kind = "points", points = [[6.0, 4.0, 3.0], [10.0, 4.0, 3.0], [14.0, 4.0, 3.0],
                                     [18.0, 4.0, 3.0]] }}
target = {{ kind = "points", points = [[6.0, 26.0, 3.0], [10.0, 26.0, 3.0], [14.0, 26.0, 3.0],
                                      [18.0, 26.0, 3.0]] }}
[limits]
max_vertical_speed = 1.0
[run]
max_steps = 200
{wall}"""


def test_a_low_wall_across_the_whole_width_is_flown_over() -> None:
    # Round the footprints there is no way: before, the swarm held at the wall's face at
    # its start height until the run timed out. Over it: up 4.5 m to 1.5 m over the 6 m
    # top, 22 m on, down 4.5 m, at least max(hypot(22, 9) / 2 m/s, 9 / 1 m/s) = 11.9 s.
    sc = parse_scenario(wall_toml(6.0), default_name="w", source="w.toml")
    result = run(sc, "eospp", seed=0, budget=Budget(generations=10))
    m = compute_metrics(result)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.min_clearance >= sc.limits.d_obs - 1e-9
    assert m.min_separation >= sc.limits.d_uav - 1e-9
    assert result.positions[:, :, 2].max() >= 6.0 + 1.0  # over the top, not through
    assert m.steps <= 100  # 60 steps the bound above


def observe(positions, targets, height: float, centers, radii) -> Observation:
    n = len(positions)
    return Observation(step=0, positions=np.asarray(positions, dtype=float),
                       targets=np.asarray(targets, dtype=float),
                       obstacle_centers=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
                       obstacle_velocities=np.zeros((0, 3)), obstacle_clearance=1.0,
                       limits=LIMITS, bounds=BOUNDS, velocities=np.zeros((n, 3)),
                       cylinder_centers=centers, cylinder_radii=radii,
                       cylinder_z=[[0.0, height]] * len(radii))


PLANNER = GuidedPlanner(PlannerSettings(), Budget(generations=1), np.random.default_rng(0))


def anchors(obs: Observation, state: GuideState | None = None
            ) -> tuple[np.ndarray, np.ndarray, GuideState]:
    """The guide stage's 3D anchors (N, 3) m, costs-to-go (N,) m and next state."""
    return Guidance().anchors_3d(PLANNER.problem(obs), GuideState() if state is None
                                 else state)


WALL = dict(centers=[[x, 15.0] for x in WALL_X], radii=[2.0] * len(WALL_X))
UAV, TARGET = [[10.0, 4.0, 3.0]], [[10.0, 26.0, 3.0]]


def test_a_building_too_tall_to_clear_is_still_routed_round() -> None:
    # One wide building in the middle of the box: 6 m high it is flown over (the anchor on
    # the straight line, at the crossing height); 15 m high its crossing height is above
    # the ceiling less the clearance (16 - 1 m), so the anchor goes round it, at the start
    # height.
    wide = dict(centers=[[11.0, 15.0]], radii=[6.0])
    low, _, _ = anchors(observe(UAV, TARGET, 6.0, **wide))
    assert low[0, 0] == 10.0 and low[0, 2] == 6.0 + CROSSING
    tall, _, _ = anchors(observe(UAV, TARGET, 15.0, **wide))
    assert tall[0, 0] < 10.0 - 0.5 and tall[0, 2] == 3.0


def test_where_going_round_is_sooner_it_still_goes_round() -> None:
    # A thin pillar 14 m high on the way: round it is a few cm longer, over it an 11.5 m
    # climb and descent: the anchor turns aside at the start height.
    thin = dict(centers=[[10.0, 15.0]], radii=[0.5])
    a, cost, state = anchors(observe(UAV, TARGET, 14.0, **thin))
    assert a[0, 2] == 3.0 and a[0, 0] != 10.0
    assert state.over is not None and not state.over.any()
    assert cost[0] < 22.0 + 1.0  # the path round: the footprint field's length


def test_the_cost_to_go_flying_over_drops_along_the_way() -> None:
    # Along the way over a wall as it is flown (climbing at 1 m/s, 1.73 m/s on, to the
    # face; up at the face to the crossing height; over; on and down to the target), each
    # point's cost-to-go is below the last: the escape stage's progress measure sees the
    # climb as progress.
    h = 6.0 + CROSSING
    way = [[10.0, 4.0 + 0.346 * k, 3.0 + 0.2 * k] for k in range(20)]  # to y 10.6, z 6.8
    way += [[10.0, 10.6, 7.0 + 0.2 * k] for k in range(3)]  # up at the face, to 7.4 m
    way += [[10.0, y, h] for y in np.arange(10.6, 19.2, 0.4)]  # over
    way += [[10.0, 19.2 + 0.4 * k, h - 0.2 * k] for k in range(16)]  # on, down
    state, costs = GuideState(), []
    for p in way:
        _, cost, state = anchors(observe([p], TARGET, 6.0, **WALL), state)
        assert state.over is not None
        costs.append(cost[0])
    assert np.all(np.diff(costs) < 0.0), np.diff(costs).max()


def test_a_uav_that_flies_over_keeps_flying_over_at_the_face_of_the_wall() -> None:
    # The wall-over family's wall (21.4 m under a 35 m ceiling, a slot at one side): from
    # the start the climb is sooner than the way round through the slot. Near the slot a
    # fresh look would go round; having chosen over, the UAV goes on over. At the face,
    # inside a footprint's inflated disc, a fresh look goes over too (the field's way out
    # of a disc's band no longer leads across the disc).
    walls = [[x, 30.0] for x in np.arange(3.0, 60.0, 5.7)]

    def seen(p):
        return Observation(step=0, positions=np.array([p]), targets=np.array([[30.0, 52.0,
                                                                               6.0]]),
                           obstacle_centers=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
                           obstacle_velocities=np.zeros((0, 3)), obstacle_clearance=1.0,
                           limits=LIMITS, bounds=[[0.0, 60.0], [0.0, 60.0], [0.0, 35.0]],
                           velocities=np.zeros((1, 3)), cylinder_centers=walls,
                           cylinder_radii=[3.0] * len(walls),
                           cylinder_z=[[0.0, 21.429]] * len(walls))

    crossing = 21.429 + CROSSING
    start, _, state = anchors(seen([30.0, 8.0, 6.0]))
    assert state.over is not None and state.over[0] and start[0, 2] == crossing
    near_slot = [50.0, 26.4, 6.0]
    _, _, fresh = anchors(seen(near_slot))
    assert fresh.over is not None and not fresh.over[0]  # why the choice sticks
    kept, _, held = anchors(seen(near_slot), state)
    assert held.over is not None and held.over[0] and kept[0, 2] == crossing
    face = [30.0, 26.4, 14.0]
    at_face, _, fresh = anchors(seen(face))
    assert fresh.over is not None and fresh.over[0] and at_face[0, 2] == crossing
    kept, _, state = anchors(seen(face), state)
    assert state.over is not None and state.over[0] and kept[0, 2] == crossing


def layered_toml(height: float) -> str:
    """`wall_toml`'s wall, and a swarm of two layers 2.5 m apart, two columns of two."""
    wall = "".join(f'[[obstacles]]\nkind = "cylinder"\ncenter = [{x}, 15.0]\nradius = 2.0\n'
                   f"z = [0.0, {height}]\n" for x in WALL_X)
    return f"""
name = "layered-wall-over"
[workspace]
bounds = {BOUNDS}
[swarm]
start = {{ kind = "points", points = [[10.0, 4.0, 3.0], [10.0, 4.0, 5.5], [14.0, 4.0, 3.0],
                                     [14.0, 4.0, 5.5]] }}
target = {{ kind = "points", points = [[10.0, 26.0, 3.0], [10.0, 26.0, 5.5],
                                      [14.0, 26.0, 3.0], [14.0, 26.0, 5.5]] }}
[limits]
max_vertical_speed = 1.0
[run]
max_steps = 200
{wall}"""


def test_a_layered_swarm_crosses_a_wall_in_its_layers() -> None:
    from eospp.planners.stages.climb import lifts

    positions = np.array([[10.0, 4.0, 3.0], [10.0, 4.0, 5.5], [14.0, 4.0, 3.0],
                          [14.0, 4.1, 5.5], [20.0, 4.0, 9.0]])
    # above its column's lowest (less than d_uav across); a UAV alone has none
    assert np.allclose(lifts(positions, np.arange(5), 1.5), [0.0, 2.5, 0.0, 2.5, 0.0])
    assert np.allclose(lifts(positions, np.array([1, 3, 4]), 1.5), 0.0)
    sc = parse_scenario(layered_toml(6.0), default_name="w", source="w.toml")
    result = run(sc, "eospp", seed=0, budget=Budget(generations=10))
    m = compute_metrics(result)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.min_separation >= sc.limits.d_uav - 1e-9
    # over the wall's footprints the upper layer flies above the lower one's crossing
    # height by d_uav at least (at one height it would pass the top after the lower one)
    over = np.abs(result.positions[:, :, 1] - 15.0) < 2.0  # (T + 1, N) over the wall
    upper, lower = result.positions[:, 1::2, 2], result.positions[:, 0::2, 2]
    assert upper[over[:, 1::2]].min() >= 6.0 + CROSSING + sc.limits.d_uav
    assert lower[over[:, 0::2]].min() >= 6.0 + 1.0
