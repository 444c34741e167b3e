"""The scenario model (docs/model.md, The scenarios and Interfaces): frozen, typed, with the
defaults of the paper's setup, and no I/O (the TOML reader is `eospp.scenario.reader`).

Randomness (obstacle placement, wind onset) stays unresolved until
`Scenario.instantiate(rng)` turns it into an `Instance`, the concrete world of one run.

A scenario is 3D when its workspace has three rows: positions, sphere obstacles,
velocities and wind are then 3-vectors, and obstacles may also be finite vertical
cylinders. A mixed swarm splits into `UAVClass`es. Both load, validate and fly (in
`eospp run` and in the environments of `eospp.env`); `require_2d` and
`require_single_class` refuse them in one line for a caller that takes neither.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np

from eospp.comms.model import Comms
from eospp.observation import Limits, required_separation
from eospp.planners.settings import PlannerSettings
from eospp.problem.assignment import AssignmentRule, assign, assign_targets, travel_times
from eospp.problem.dynamics import Dynamics
from eospp.scenario.errors import ScenarioError
from eospp.scenario.formations import Formation


class ObstacleKind(StrEnum):
    SPHERE = "sphere"  # a disc in 2D, a ball in 3D; may move at constant velocity
    CYLINDER = "cylinder"  # 3D only: vertical, finite, static (a building or a pillar)


@dataclass(frozen=True)
class Obstacle:
    """A disc (2D) or sphere (3D) obstacle, optionally moving at constant velocity, or a
    static finite vertical cylinder (3D): axis through `center` = (x, y), z in `z`."""

    center: tuple[float, ...]  # m, (x, y) or (x, y, z); a cylinder's axis: (x, y)
    radius: float  # m
    velocity: tuple[float, ...] = (0.0, 0.0)  # m/s, as many components as the workspace
    kind: ObstacleKind = ObstacleKind.SPHERE
    z: tuple[float, float] | None = None  # m, a cylinder's (bottom, top)

    def __post_init__(self) -> None:
        """A static obstacle's velocity has as many zeros as the workspace has axes."""
        dims = 3 if self.kind == ObstacleKind.CYLINDER else len(self.center)
        if not any(self.velocity) and len(self.velocity) != dims:
            object.__setattr__(self, "velocity", (0.0,) * dims)


@dataclass(frozen=True)
class UAVClass:
    """One class of a mixed swarm (`[[swarm.classes]]`): `count` consecutive UAVs of the
    start formation with their own size and speeds. A pair must stay
    `observation.required_separation(r_i, r_j)` apart."""

    count: int
    radius: float  # m
    speed_levels: tuple[float, ...]  # m/s, first 0 (hover), strictly increasing
    max_vertical_speed: float | None = None  # m/s, 3D; None: the swarm's limit


@dataclass(frozen=True)
class RandomObstacles:
    """Obstacles sampled per run from the run's seed (docs/model.md, The scenarios `obstacle`,
    `obstacle-blocking`)."""

    count: int = 1
    radius: float = 2.5  # m
    placement: str = "uniform"  # "uniform" | "blocking"


@dataclass(frozen=True)
class Gust:
    step: int
    velocity: tuple[float, ...]  # m/s, as many components as the workspace


@dataclass(frozen=True)
class Wind:
    """Unobserved wind (paper eq. 2): `velocity` from the onset on, then the gusts."""

    velocity: tuple[float, ...] = (0.0, 0.0)  # m/s, as many components as the workspace
    onset_step: int | None = 0
    onset_range: tuple[int, int] | None = None
    gusts: tuple[Gust, ...] = ()


@dataclass(frozen=True)
class RunSettings:
    max_steps: int = 500
    arrival_tolerance: float = 0.25  # m
    collision_distance: float = 0.5  # m
    offline: bool = False  # plan each step to the preset's own stopping rule (a cap on
    # generations, or convergence) with no wall-clock budget: a transition planned ahead


@dataclass(frozen=True)
class Dropout:
    uav: int  # index in the start formation
    step: int


@dataclass(frozen=True)
class Faults:
    position_noise: float = 0.0  # m, std of the noise on observed positions
    sensing_range: float | None = None  # m; None: every obstacle is observed
    dropouts: tuple[Dropout, ...] = ()


@dataclass(frozen=True)
class Waypoint:
    """One formation of a show sequence (`[[swarm.waypoints]]`), held `hold` s on arrival.

    `colors` is the formation's light: empty (the drones keep the colour they had, white at
    the start), one "#rrggbb" for every point (`color` in a file), or one for each point in
    the formation's order (`colors`); a drone shows the colour of the point it flies to.
    """

    formation: Formation
    hold: float = 0.0  # s
    colors: tuple[str, ...] = ()  # "#rrggbb" each


@dataclass(frozen=True)
class Takeoff:
    """`[show.takeoff]`: a ground grid of homes, one per drone, `spacing` apart, from which
    every drone climbs straight up to `altitude` above the ground (the workspace's lowest z)
    before the first formation."""

    rows: int
    cols: int
    spacing: float  # m, between neighbouring homes
    center: tuple[float, float]  # m, (x, y) of the grid's centre on the ground
    altitude: float = 3.0  # m above the ground
    rotation: float = 0.0  # degrees, counter-clockwise about the vertical axis

    def ground(self, floor: float) -> np.ndarray:
        """(rows·cols, 3) float, m: the homes at height `floor`, in grid order."""
        flat = Formation(kind="grid", rows=self.rows, cols=self.cols, spacing=self.spacing,
                         center=self.center, rotation=self.rotation).positions()
        return np.column_stack([flat, np.full(len(flat), float(floor))])


@dataclass(frozen=True)
class Landing:
    """`[show] landing`: after the last formation every drone descends to `altitude` above a
    ground point (`homes`: the take-off grid; else the grid `rows` × `cols`, `spacing` apart
    at `center`), then lands on it; which drone lands where is the leg's assignment, so each
    lands on a point of its own."""

    homes: bool = True
    rows: int = 0
    cols: int = 0
    spacing: float = 0.0  # m
    center: tuple[float, float] = (0.0, 0.0)  # m, (x, y)
    rotation: float = 0.0  # degrees

    def ground(self, takeoff: Takeoff, floor: float) -> np.ndarray:
        """(N, 3) float, m: the landing points at height `floor`."""
        if self.homes:
            return takeoff.ground(floor)
        return replace(takeoff, rows=self.rows, cols=self.cols, spacing=self.spacing,
                       center=self.center, rotation=self.rotation).ground(floor)


@dataclass(frozen=True)
class ShowSettings:
    """The `[show]` table: the limits the show safety report checks, the height a 2-D show
    is exported at, the show clock's start, and the take-off and landing flown as legs (3D).
    The limits' defaults are those of drone-show tools."""

    min_distance: float = 3.0  # m, between any two drones
    max_horizontal_speed: float = 10.0  # m/s, |v_xy|
    max_vertical_speed: float = 2.0  # m/s, |v_z|
    max_acceleration: float = 4.0  # m/s²
    altitude: float | None = None  # m, a 2-D show's height (None: `[plant] altitude`)
    start_time: float = 0.0  # s, the show time of the first sample
    takeoff: Takeoff | None = None
    landing: Landing | None = None


EXPORT_ROUNDING = 5e-5  # m: the exports write positions to 0.1 mm (`results.export.
# POSITION_DECIMALS`), each within this of the flown one


def show_acceleration_margin(max_acceleration: float, tau: float) -> float:
    """m/s²: how far below a show's `max_acceleration` the planner's limit stays, so that
    neither the rounding of the flown positions (1e-6 of the limit) nor that of the
    exported ones (three samples of an acceleration each within EXPORT_ROUNDING per axis:
    4 EXPORT_ROUNDING √3 / τ²) puts an acceleration read back from the files above the
    show's limit (as the show built-ins' d_uav sits 0.1 m above min_distance)."""
    return 1e-6 * max_acceleration + 4.0 * EXPORT_ROUNDING * math.sqrt(3.0) / (tau * tau)


def show_dynamics(show: ShowSettings | None, limits: Limits) -> Dynamics | None:
    """The acceleration limit a `[show]` sets for the planner and the plant when the
    scenario has no `[dynamics]`: None without a show, or when the speed levels cannot
    break it (the largest change, a reversal at the top speed, 2 s_max / τ, is within
    it); else `max_acceleration` less `show_acceleration_margin` (and never below half of
    it)."""
    if show is None or 2.0 * limits.s_max / limits.tau <= show.max_acceleration:
        return None
    a = show.max_acceleration
    return Dynamics(max_acceleration=max(0.5 * a, a - show_acceleration_margin(a, limits.tau)))


class PlantKind(StrEnum):
    """What executes the planner's commands (`[plant] kind`)."""

    KINEMATIC = "kinematic"  # eq. (2), through the `[dynamics]` limits when given
    PYFLYT = "pyflyt"  # simulated quadrotors (PyFlyt), velocity set-points at the physics rate


@dataclass(frozen=True)
class PlantSettings:
    """The `[plant]` table. The margins are added to d_uav and d_obs in what the planner
    observes (the run is still judged by the scenario's); `max_acceleration` is the limit
    the planner predicts with on this plant when the scenario has no `[dynamics]`. None:
    the kind's default (`eospp.world.plants.plant_defaults`; 0 and none for kinematic)."""

    kind: PlantKind = PlantKind.KINEMATIC
    altitude: float = 10.0  # m, the hover height a 2-D scenario flies at
    separation_margin: float | None = None  # m
    clearance_margin: float | None = None  # m
    max_acceleration: float | None = None  # m/s²

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", PlantKind(self.kind))
        except ValueError:
            raise ValueError(f"plant.kind: must be one of {', '.join(PlantKind)}, got "
                             f"{self.kind!r}") from None


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str = ""
    bounds: tuple[tuple[float, float], ...] = ((0.0, 60.0), (0.0, 60.0))  # m, x, y (, z)
    start: Formation = Formation(kind="grid")
    target: Formation = Formation(kind="circle")
    limits: Limits = Limits()
    obstacles: tuple[Obstacle, ...] = ()
    random_obstacles: RandomObstacles | None = None
    wind: Wind | None = None
    run: RunSettings = RunSettings()
    planner: PlannerSettings = PlannerSettings()
    faults: Faults = Faults()
    # "auto" by default: the planner's choice (the model's Hungarian for the paper preset, the
    # baseline and the peers that do not assign; makespan first for the guided preset;
    # CAPT's squared distances), online swaps included; an explicit rule wins for every
    # planner: "hungarian" (docs/model.md, The problem), "fixed" (UAV i flies to target point i, as
    # in the swap benchmarks of ORCA and CBF papers: a min-sum assignment never makes groups swap),
    # "bottleneck" (makespan first), "squared" (CAPT's)
    assignment: AssignmentRule = AssignmentRule.AUTO
    classes: tuple[UAVClass, ...] = ()  # a mixed swarm, in start order; (): one default
    # class of radius d_uav / 2 with limits.speed_levels
    # a show sequence: the formations flown one after the other (the first is `target`);
    # empty: the single target formation
    waypoints: tuple[Waypoint, ...] = ()
    plant: PlantSettings = PlantSettings()
    show: ShowSettings | None = None  # a drone show: its limits, take-off and landing; with a
    # take-off its homes are the start (`start_positions`; the reader sets `start` to them)
    comms: Comms | None = None  # the `[comms]` network a decentralised planner's UAVs
    # broadcast on (None: none given; every other planner plans centrally and ignores it)

    @property
    def floor(self) -> float:
        """m: the ground a 3-D show takes off from and lands on, the workspace's lowest z."""
        return float(self.bounds[2][0])

    @property
    def size(self) -> int:
        return len(self.start_positions())

    @property
    def dimensions(self) -> int:
        """2 or 3: the rows of workspace.bounds."""
        return len(self.bounds)

    def start_positions(self) -> np.ndarray:
        """(N, D) float, m: the homes on the ground of a show with a take-off, else the start
        formation."""
        if self.show is not None and self.show.takeoff is not None:
            return self.show.takeoff.ground(self.floor)
        return self.start.positions()

    def target_positions(self) -> np.ndarray:
        """(N, D) float, m."""
        return self.target.positions(self.size)

    def class_index(self) -> np.ndarray:
        """(N,) int: each UAV's index in `classes` (all 0 without classes)."""
        if not self.classes:
            return np.zeros(self.size, dtype=np.intp)
        return np.repeat(np.arange(len(self.classes)), [c.count for c in self.classes])

    def uav_radii(self) -> np.ndarray:
        """(N,) float, m: each UAV's radius (d_uav / 2 without classes)."""
        if not self.classes:
            return np.full(self.size, self.limits.uav_radius)
        return np.array([c.radius for c in self.classes])[self.class_index()]

    def speed_table(self) -> np.ndarray:
        """(N, L) float, m/s: each UAV's speed levels, L the most any class has; a class
        with fewer repeats its top speed (every row limits.speed_levels without classes)."""
        if not self.classes:
            levels = np.asarray(self.limits.speed_levels, dtype=float)
            return np.repeat(levels[None, :], self.size, axis=0)
        width = max(len(c.speed_levels) for c in self.classes)
        rows = np.array([list(c.speed_levels) + [c.speed_levels[-1]] * (width - len(
            c.speed_levels)) for c in self.classes], dtype=float)
        return rows[self.class_index()]

    def vertical_speeds(self) -> np.ndarray | None:
        """(N,) float, m/s: each UAV's limit on |v_z| (3D), its class's max_vertical_speed
        (the reader fills in limits.max_vertical_speed); a class without one has its top
        speed, which bounds |v_z| anyway. None when no UAV has a limit."""
        if not self.classes:
            climb = self.limits.max_vertical_speed
            return None if climb is None else np.full(self.size, climb)
        if all(c.max_vertical_speed is None for c in self.classes):
            return None
        return np.array([c.speed_levels[-1] if c.max_vertical_speed is None
                         else c.max_vertical_speed for c in self.classes])[self.class_index()]

    def separations(self) -> np.ndarray:
        """(N, N) float, m: the separation each pair must keep (d_uav without classes)."""
        r = self.uav_radii()
        return np.asarray(required_separation(r[:, None], r[None, :]))

    def leg_positions(self) -> list[np.ndarray]:
        """The target points of each leg of the flight, in order: (N, D) float, m each (the
        waypoints' formations, else the one target formation), a show's take-off (the
        homes at take-off altitude) first and its landing (above the landing points at
        that altitude, then on them) last."""
        n = self.size
        if not self.waypoints:
            legs = [self.target.positions(n)]
        else:
            legs = [w.formation.positions(n) for w in self.waypoints]
        show = self.show
        if show is None or show.takeoff is None:
            return legs
        lift = np.array([0.0, 0.0, show.takeoff.altitude])
        homes = show.takeoff.ground(self.floor)
        legs.insert(0, homes + lift)
        if show.landing is not None:
            ground = show.landing.ground(show.takeoff, self.floor)
            legs += [ground + lift, ground]
        return legs

    def leg_holds(self) -> tuple[float, ...]:
        """s: how long each leg's formation is held after arrival, as `leg_positions`
        lists the legs (0 for a take-off, a landing and the one target formation)."""
        holds = [w.hold for w in self.waypoints] or [0.0]
        show = self.show
        if show is None or show.takeoff is None:
            return tuple(holds)
        return (0.0, *holds, *((0.0, 0.0) if show.landing is not None else ()))

    def leg_colors(self) -> list[tuple[str, ...]]:
        """Each leg's light colours ("#rrggbb": one for every drone, or one a point; none:
        the light stays as it was), as `leg_positions` lists the legs (none for a take-off
        and a landing)."""
        colors = [w.colors for w in self.waypoints] or [()]
        show = self.show
        if show is None or show.takeoff is None:
            return colors
        return [(), *colors, *([(), ()] if show.landing is not None else [])]

    def fixed_legs(self) -> tuple[bool, ...]:
        """Per leg (as `leg_positions`): whether its assignment is fixed by index rather
        than chosen: a show's landing back on the homes (the descent above them and the
        touchdown), so that every drone lands on the home it took off from (drone i's
        home is the take-off grid's point i). A landing grid's legs are assigned."""
        legs = len(self.leg_positions())
        show = self.show
        if show is None or show.takeoff is None or show.landing is None \
                or not show.landing.homes:
            return (False,) * legs
        return (False,) * (legs - 2) + (True, True)

    def hold_steps(self) -> tuple[int, ...]:
        """Steps each leg's formation is held after arrival (`leg_holds` in steps)."""
        tau = self.limits.tau
        return tuple(max(0, math.ceil(h / tau - 1e-9)) for h in self.leg_holds())

    def validate(self) -> None:
        """Check this scenario by the rules a scenario file is read by (one home: the
        reader, `eospp.scenario.reader.check_scenario`), so one built or changed in code
        (`dataclasses.replace`) is held to them too; raises `ScenarioError` (a ValueError)
        naming the field, e.g. `run.collision_distance: must be > 0, got -1`. `eospp.run`
        and `eospp.simulate` call it before they fly. The reader is imported here, at call
        time: it imports this module, so this module cannot import it at its top."""
        importlib.import_module("eospp.scenario.reader").check_scenario(self)

    def with_planner(self, **changes: Any) -> Scenario:
        """A copy with planner settings changed (e.g. `collision_check="endpoint"`)."""
        return replace(self, planner=replace(self.planner, **changes))

    def instantiate(self, rng: np.random.Generator) -> Instance:
        """Resolve the scenario's randomness into the concrete world of one run."""
        start = self.start_positions()
        legs = self.leg_positions()
        targets = np.vstack(legs)
        dims = self.dimensions
        balls = [o for o in self.obstacles if o.kind == ObstacleKind.SPHERE]
        cylinders = [o for o in self.obstacles if o.kind == ObstacleKind.CYLINDER]
        centers = [o.center for o in balls]
        radii = [o.radius for o in balls]
        velocities = [o.velocity for o in balls]
        if self.random_obstacles is not None and self.random_obstacles.count > 0:
            for center in _sample_obstacles(self, start, targets, legs[0], rng):
                centers.append(center)
                radii.append(self.random_obstacles.radius)
                velocities.append((0.0,) * dims)
        wind_changes: list[tuple[int, tuple[float, ...]]] = []
        onset = None
        if self.wind is not None:
            if self.wind.onset_range is not None:
                lo, hi = self.wind.onset_range
                onset = int(rng.integers(lo, hi + 1))
            else:
                onset = int(self.wind.onset_step or 0)
            wind_changes.append((onset, self.wind.velocity))
            wind_changes.extend((g.step, g.velocity) for g in self.wind.gusts)
            wind_changes.sort(key=lambda c: c[0])
        return Instance(
            scenario=self,
            start=start,
            targets=targets,
            obstacle_centers=np.array(centers, dtype=float).reshape(-1, dims),
            obstacle_radii=np.array(radii, dtype=float),
            obstacle_velocities=np.array(velocities, dtype=float).reshape(-1, dims),
            wind_onset=onset,
            wind_changes=tuple(wind_changes),
            cylinder_centers=np.array([o.center for o in cylinders], dtype=float).reshape(-1, 2),
            cylinder_radii=np.array([o.radius for o in cylinders], dtype=float),
            cylinder_z=np.array([o.z for o in cylinders], dtype=float).reshape(-1, 2),
            leg_starts=tuple(int(k) for k in np.cumsum([0] + [len(g) for g in legs])),
            hold_steps=self.hold_steps(),
            fixed_legs=self.fixed_legs(),
        )


@dataclass(frozen=True, eq=False)
class Instance:
    """One run's concrete world: formations, obstacles at t = 0, the wind schedule."""

    scenario: Scenario
    start: np.ndarray  # (N, 2) float, m
    targets: np.ndarray  # (N, 2) float, m — target points, not yet assigned
    obstacle_centers: np.ndarray  # (M, 2) float, m, at step 0
    obstacle_radii: np.ndarray  # (M,) float, m
    obstacle_velocities: np.ndarray  # (M, 2) float, m/s
    wind_onset: int | None  # first step with wind, None without wind
    wind_changes: tuple[tuple[int, tuple[float, ...]], ...]  # (step, velocity) sorted
    # 3D: the static vertical cylinders (the discs/spheres above are the moving kind)
    cylinder_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (C, 2)
    # float, m, the axis
    cylinder_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (C,) float, m
    cylinder_z: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (C, 2) float,
    # m, (bottom, top)
    # `targets` holds every leg's target points, leg k's at rows leg_starts[k]:leg_starts[k+1]
    leg_starts: tuple[int, ...] = (0,)
    hold_steps: tuple[int, ...] = (0,)  # per leg
    fixed_legs: tuple[bool, ...] = ()  # per leg, whether its assignment is by index
    # (`Scenario.fixed_legs`; empty: none is)

    def __post_init__(self) -> None:
        if self.leg_starts == (0,):  # built without legs: one leg, the whole target set
            object.__setattr__(self, "leg_starts", (0, len(self.targets)))

    @property
    def legs(self) -> int:
        return len(self.leg_starts) - 1

    def leg_fixed(self, leg: int) -> bool:
        """Whether leg `leg`'s assignment is by index (`Scenario.fixed_legs`)."""
        return leg < len(self.fixed_legs) and self.fixed_legs[leg]

    def leg_targets(self, leg: int) -> np.ndarray:
        """(K, D) float, m: the target points of leg `leg`."""
        return self.targets[self.leg_starts[leg]:self.leg_starts[leg + 1]]

    def obstacles_at(self, step: int) -> np.ndarray:
        """Disc or sphere centres at the start of `step`: (M, D) float, m (cylinders are
        static)."""
        tau = self.scenario.limits.tau
        return self.obstacle_centers + self.obstacle_velocities * (tau * step)

    def wind_at(self, step: int) -> np.ndarray:
        """Wind velocity during `step`: (D,) float, m/s (zero before the onset)."""
        current = (0.0,) * self.scenario.dimensions
        for change_step, velocity in self.wind_changes:
            if change_step <= step:
                current = velocity
            else:
                break
        return np.array(current, dtype=float)


def _sample_obstacles(
    scenario: Scenario, start: np.ndarray, targets: np.ndarray, first: np.ndarray,
    rng: np.random.Generator
) -> list[tuple[float, ...]]:
    """Random obstacle centres, resampled while too close to a start or target point (of any
    leg); "blocking" stands on the straight paths to the first leg's targets."""
    spec = scenario.random_obstacles
    assert spec is not None
    keep_out = spec.radius + scenario.limits.d_obs + scenario.planner.delta
    points = np.vstack([start, targets])
    if spec.placement == "blocking" and scenario.classes:  # as the world assigns: by time
        top = scenario.speed_table().max(axis=1)
        assigned = first[assign(AssignmentRule.HUNGARIAN, start, first,
                                cost=travel_times(start, first, top))]
    elif spec.placement == "blocking":
        assigned = first[assign_targets(start, first)]
    centers: list[tuple[float, ...]] = []
    for k in range(spec.count):
        for _ in range(10_000):
            if spec.placement == "blocking":
                i = int(rng.integers(len(start)))
                frac = rng.uniform(0.3, 0.7)
                c = start[i] + frac * (assigned[i] - start[i])
            else:  # one draw per axis, x first
                c = np.array([rng.uniform(lo, hi) for lo, hi in scenario.bounds])
            if np.min(np.linalg.norm(points - c, axis=1)) >= keep_out:
                centers.append(tuple(float(v) for v in c))
                break
        else:
            raise ScenarioError(
                f"random_obstacles: could not place obstacle {k + 1} at least {keep_out:g} m "
                "from every start and target point in 10000 tries"
            )
    return centers


def require_2d(scenario: Scenario) -> None:
    """Refuse a 3D scenario in one line for a caller that takes 2D only (`eospp run`,
    `eospp.run` and the environments fly 3D)."""
    if scenario.dimensions != 2:
        raise ScenarioError(f"workspace.bounds: {scenario.name!r} is 3D; 2D only here "
                            "(eospp run, eospp.run and eospp.env fly 3D scenarios)")


def require_single_class(scenario: Scenario) -> None:
    """Refuse a mixed swarm in one line for a caller that takes one airframe only (`eospp
    run`, `eospp.run` and the environments fly mixed swarms). A single class equal to
    the default one (radius d_uav / 2, the swarm's speed levels and vertical speed) is no
    mix and passes."""
    default = UAVClass(count=scenario.size, radius=scenario.limits.uav_radius,
                       speed_levels=scenario.limits.speed_levels,
                       max_vertical_speed=scenario.limits.max_vertical_speed)
    if scenario.classes and scenario.classes != (default,):
        raise ScenarioError(f"swarm.classes: {scenario.name!r} is a mixed swarm; one class "
                            "only here (eospp run, eospp.run and eospp.env fly mixed swarms)")
