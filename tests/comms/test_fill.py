"""A tight target formation filled from the inside out on board: the agreed hull layers,
the staging points, and who waits for whom."""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.comms.fill import EXPANDED, TAKEN, FillOrder, _layers
from eospp.comms.model import comms_preset
from eospp.optimizers.budget import Budget
from eospp.results.metrics import compute_metrics
from eospp.scenario.families import generate
from eospp.world.loop import run

D_UAV = 1.5
BOUNDS = np.array([[0.0, 100.0], [0.0, 100.0]])


def _grid(rows: int, cols: int, spacing: float, centre: tuple[float, float] = (50.0, 50.0)
          ) -> np.ndarray:
    y, x = np.mgrid[0:rows, 0:cols]
    points = np.column_stack([x.ravel(), y.ravel()]).astype(float) * spacing
    return points - points.mean(axis=0) + np.asarray(centre)


def test_a_grids_hull_layers_go_inwards() -> None:
    assert _layers(_grid(3, 3, 2.5)).reshape(3, 3).tolist() == [[0, 0, 0], [0, 1, 0],
                                                               [0, 0, 0]]
    five = _layers(_grid(5, 5, 2.5)).reshape(5, 5)
    assert five[2, 2] == 2 and five[1, 1:4].tolist() == [1, 1, 1]
    assert five[0].tolist() == [0] * 5 and five[:, 0].tolist() == [0] * 5
    # a 3 x 4 grid: its middle row's two inner points are one layer (a line)
    assert _layers(_grid(3, 4, 2.5)).reshape(3, 4)[1].tolist() == [0, 1, 1, 0]
    assert _layers(_grid(1, 4, 2.5)).tolist() == [0, 0, 0, 0]  # a line is one layer


def test_no_order_where_no_point_is_shut_in() -> None:
    assert FillOrder.of(_grid(3, 3, 4.0), D_UAV, BOUNDS) is None  # not tight
    assert FillOrder.of(_grid(2, 5, 2.5), D_UAV, BOUNDS) is None  # tight, all on the hull


def test_the_staging_points_leave_room_to_pass_between() -> None:
    order = FillOrder.of(_grid(5, 5, 2.5), D_UAV, BOUNDS)
    assert order is not None
    gaps = np.linalg.norm(order.stage[:, None] - order.stage[None], axis=2)
    assert gaps[np.triu_indices(25, k=1)].min() >= EXPANDED * D_UAV + 2.0 - 1e-9
    # each staging point is on the ray from the centroid through its target
    out = order.stage - order.points.mean(axis=0)
    way = order.points - order.points.mean(axis=0)
    assert np.allclose(out[:, 0] * way[:, 1] - out[:, 1] * way[:, 0], 0.0)


def test_a_shallower_uav_waits_until_it_hears_every_deeper_point_taken() -> None:
    points = _grid(3, 3, 2.5)
    order = FillOrder.of(points, D_UAV, BOUNDS)
    assert order is not None
    centre, corner = points[4], points[0]
    nobody = np.zeros((0, 2))
    assert np.allclose(order.aim(corner, nobody, nobody), order.stage[0])
    assert np.allclose(order.aim(centre, nobody, nobody), centre)  # the deepest flies in
    near = centre + np.array([TAKEN * 0.9, 0.0])
    assert np.allclose(order.aim(corner, near[None], centre[None]), corner)
    far = centre + np.array([TAKEN * 1.1, 0.0])
    assert np.allclose(order.aim(corner, far[None], centre[None]), order.stage[0])
    # a UAV there that aims elsewhere has not taken the point
    assert np.allclose(order.aim(corner, near[None], points[1][None]), order.stage[0])
    # a target outside the agreed set is flown to directly
    assert np.allclose(order.aim(corner + 7.0, nobody, nobody), corner + 7.0)


def test_a_uav_waits_only_for_the_deeper_points_near_its_own() -> None:
    """The 5 x 5 at 2.5 m: a corner waits for the inner ring's points within two tight
    gaps (6 m) of it, not for the far side of the ring, which may be out of radio range
    of its staging point."""
    points = _grid(5, 5, 2.5)
    order = FillOrder.of(points, D_UAV, BOUNDS)
    assert order is not None
    corner = points[0]
    deeper = np.flatnonzero(order.layer > 0)
    near = deeper[np.linalg.norm(points[deeper] - corner, axis=1) <= order.near]
    assert 0 < len(near) < len(deeper)
    assert np.allclose(order.aim(corner, points[near], points[near]), corner)
    assert np.allclose(order.aim(corner, points[near[1:]], points[near[1:]]),
                       order.stage[0])


def test_a_crowd_whose_centre_target_was_shut_in_arrives() -> None:
    """Instance 0 of `eospp scenarios generate crowd --count 6 --seed 9`, run 0 of `eospp
    compare --comms lossy --generations 10` (child 0 of SeedSequence(0)): its 3 x 3
    targets 2.5 m apart were taken from the outside in, and UAV 4, aiming at the centre,
    hovered outside the ring from step 531 to the cut at 900."""
    _, base = next(iter(generate("crowd", 1, seed=9)))
    scenario = dataclasses.replace(base, comms=comms_preset("lossy"),
                                   run=dataclasses.replace(base.run, max_steps=250))
    result = run(scenario, "eospp-dec", seed=4334430513956379144,
                 budget=Budget(generations=10))
    assert result.outcome == "success"
    assert compute_metrics(result).safety_violations == 0
