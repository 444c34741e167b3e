"""The small protocol every planner implements: `plan(observation) -> Plan`, and what the
planners share around it."""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import min_distance_over_step, min_distance_to_cylinder
from eospp.observation import (
    SEPARATION_MARGIN,
    Observation,
    Plan,
    required_separation,
    velocity_3d,
)
from eospp.planners.errors import PEER_EXTRA, PlannerUnavailable
from eospp.planners.errors import NotApplicable as NotApplicable  # the errors' one home
from eospp.planners.errors import supports_mixed_swarms as supports_mixed_swarms
from eospp.problem.step import StepProblem


def check_dimension(observation: Observation, planner: object) -> None:
    """ValueError naming the dimension when `planner` (its `dimensions`, default (2,)) does
    not plan in the observation's: the registry refuses such a scenario before the flight
    (`NotApplicable`); this is the same answer for a caller that builds the planner itself."""
    dimensions = tuple(getattr(planner, "dimensions", (2,)))
    if observation.dimension not in dimensions:
        name = getattr(planner, "name", type(planner).__name__)
        only = " and ".join(f"{d}D" for d in dimensions)
        raise ValueError(f"observation: planner {name!r} plans in {only} only, got a "
                         f"{observation.dimension}D observation ({observation.dimension} rows "
                         "of bounds)")


def require_extra(module: str, planner: str, extra: str = PEER_EXTRA) -> ModuleType:
    """Import `module` for `planner`, or raise PlannerUnavailable naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise PlannerUnavailable(f"planner {planner!r} needs the {module!r} package: "
                                 f"{extra}") from None


def commanded_violation(observation: Observation, speeds: np.ndarray, headings: np.ndarray,
                        elevations: np.ndarray | None = None) -> float:
    """Total hard-constraint violation (swept check, m) of commanded controls, eq. (1).

    For planners that do not solve the step's problem themselves (the held baseline, the
    velocity peers): their plan's `feasible` is whether this is 0. speeds: (N,) m/s, any
    values; headings: (N,) rad; elevations: (N,) rad, 3D only (None: level). A 2D
    observation is measured by the step problem; a 3D one by `_violation_3d`.
    """
    if observation.dimension == 3:  # buildings and the vertical limits: `_violation_3d`
        e = np.zeros(len(speeds)) if elevations is None else np.asarray(elevations, float)
        return _violation_3d(observation, velocity_3d(np.asarray(speeds, dtype=float),
                                                      np.asarray(headings, dtype=float), e))
    lim = observation.limits
    speeds = np.asarray(speeds, dtype=float)
    problem = StepProblem.build(
        observation.positions, observation.targets, speed_table=speeds[:, None],
        tau=lim.tau, d_uav=lim.d_uav, bounds=observation.bounds,
        obstacle_centers=observation.obstacle_centers,
        obstacle_radii=observation.obstacle_radii,
        obstacle_velocities=observation.obstacle_velocities,
        obstacle_clearance=observation.obstacle_clearance, collision_check="swept",
        uav_radii=observation.uav_radii, separation_margin=SEPARATION_MARGIN)
    # Each UAV has one "level", its commanded speed (level 0 of its own row).
    index = np.zeros((1, len(speeds)), dtype=np.int64)
    return float(problem.evaluate(index, np.asarray(headings, dtype=float)[None, :])
                 .violation[0])


def _violation_3d(observation: Observation, velocities: np.ndarray) -> float:
    """m: the hard constraints of docs/model.md, The problem in 3D for straight motions at
    `velocities` ((N, 3) m/s) over one step, each summed where it fails: separation below d_uav (a
    mixed swarm: below each pair's required_separation), clearance to spheres below their clearance
    and to cylinders below d_obs (all swept), end points outside the workspace (x, y and z),
    vertical speed above each UAV's limit (`Observation.vertical_speeds`).

    The world's executed checks in 3D, on the predicted motion: a velocity peer commands
    any speed, which the 3D step problem (levels, headings, elevations, one speed table for
    the swarm) does not pose, so this is measured directly, as the world measures it.
    """
    lim, tau = observation.limits, observation.limits.tau
    pos = observation.positions
    move = tau * velocities
    end = pos + move
    total = 0.0
    n = len(pos)
    if n > 1:
        reach = float(np.linalg.norm(move, axis=1).max())
        radii = observation.uav_radii
        widest = lim.d_uav if radii is None else float(
            required_separation(radii.max(), radii.max()))
        pairs = cKDTree(pos).query_pairs(widest + 2.0 * reach, output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d = min_distance_over_step(pos[i] - pos[j], move[i] - move[j])
            need = lim.d_uav if radii is None else required_separation(radii[i], radii[j])
            total += float(np.maximum(need - d, 0.0).sum())
    centers = observation.obstacle_centers
    if len(centers):
        rel0 = pos[:, None, :] - centers[None, :, :]
        rel_move = move[:, None, :] - tau * observation.obstacle_velocities[None, :, :]
        gap = min_distance_over_step(rel0, rel_move) - observation.obstacle_radii
        total += float(np.maximum(observation.obstacle_clearance - gap, 0.0).sum())
    assert observation.cylinder_centers is not None and observation.cylinder_radii is not None
    assert observation.cylinder_z is not None  # empty arrays when none
    if len(observation.cylinder_radii):
        axis = np.column_stack([observation.cylinder_centers,
                                np.zeros(len(observation.cylinder_radii))])
        z = observation.cylinder_z
        gap = min_distance_to_cylinder(pos[:, None, :] - axis[None, :, :], move[:, None, :],
                                       observation.cylinder_radii, z[:, 0], z[:, 1])
        total += float(np.maximum(lim.d_obs - gap, 0.0).sum())
    low, high = observation.bounds[:, 0], observation.bounds[:, 1]
    total += float((np.maximum(low - end, 0.0) + np.maximum(end - high, 0.0)).sum())
    climb = observation.vertical_speeds()
    if climb is not None:
        total += tau * float(np.maximum(np.abs(velocities[:, 2]) - climb, 0.0).sum())
    return total


class Planner(Protocol):
    """A planner is created for one run and asked once per step. It may also define
    `prepare(observation) -> None`, which the world calls once before its first, timed,
    step (to load what that run's dimension needs)."""

    name: str

    def plan(self, observation: Observation) -> Plan: ...


def step_arguments_3d(observation: Observation, moving: bool = False,
                      cylinder_velocity: np.ndarray | None = None) -> dict:
    """`StepProblem.build`'s arguments of the third dimension (none in 2D): the buildings
    (cylinders, kept d_obs off); with `moving`, the buildings' velocity in the step's frame
    (3,) m/s and the vertical speed limit, which a moving UAV's commands keep."""
    if observation.dimension == 2:  # the buildings and the vertical limit are 3D's own
        return {}
    out = dict(cylinder_centers=observation.cylinder_centers,
               cylinder_radii=observation.cylinder_radii, cylinder_z=observation.cylinder_z,
               cylinder_clearance=observation.limits.d_obs)
    if moving:
        out.update(cylinder_velocity=cylinder_velocity,
                   max_vertical_speed=observation.vertical_speeds())
    return out
