"""Scenario model, formations, TOML loading and validation (SPEC §4, §7).

A `Scenario` is the validated content of a scenario file: frozen, typed, with the defaults of
the paper's setup. Randomness (obstacle placement, wind onset) stays unresolved until
`Scenario.instantiate(rng)` turns it into an `Instance`, the concrete world of one run.
Validation happens here, at the boundary; everything downstream works on plain arrays.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from eospp.assignment import assign_targets
from eospp.es import Budget, ESConfig

BUILTIN_PACKAGE = "eospp.scenarios"
MAX_MAGNITUDE = 1e9  # any number in a file: beyond this, products and squares overflow
MAX_COUNT = 10**9  # any integer in a file (steps, sizes, indices)
MAX_UAVS = 100_000  # swarm size
MAX_RANDOM_OBSTACLES = 10_000
MAX_ES_SIZE = 100_000  # mu, lambda, tournament size: beyond this one generation exhausts memory
PRESETS = ("paper", "fast")  # [planner] preset: the optimizer the eospp planner runs


class ScenarioError(ValueError):
    """A scenario file or value is invalid; the message names the field and the problem."""


# --------------------------------------------------------------------------- model


@dataclass(frozen=True)
class Formation:
    """A set of points described by a kind and its parameters (SPEC §7 `[swarm]`)."""

    kind: str  # "grid" | "circle" | "line" | "points"
    center: tuple[float, float] = (30.0, 30.0)  # m
    rows: int = 3
    cols: int = 3
    spacing: float = 2.0  # m
    radius: float = 25.0  # m
    count: int | None = None  # None: as many as the swarm (targets) / required (start)
    rotation: float = 0.0  # degrees, counter-clockwise
    points: tuple[tuple[float, float], ...] = ()

    def size(self) -> int | None:
        """Number of points, or None when it follows the swarm size."""
        if self.kind == "grid":
            return self.rows * self.cols
        if self.kind == "points":
            return len(self.points)
        return self.count

    def positions(self, count: int | None = None) -> np.ndarray:
        """The formation's points: (n, 2) float, m. `count` fills in an unset size."""
        n = self.size() if self.size() is not None else count
        if n is None:
            raise ScenarioError(f"formation '{self.kind}' needs a count")
        theta = math.radians(self.rotation)
        rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        if self.kind == "points":
            return np.array(self.points, dtype=float).reshape(n, 2)
        if self.kind == "grid":
            xs = (np.arange(self.cols) - (self.cols - 1) / 2.0) * self.spacing
            ys = (np.arange(self.rows) - (self.rows - 1) / 2.0) * self.spacing
            gx, gy = np.meshgrid(xs, ys)
            local = np.column_stack([gx.ravel(), gy.ravel()])
        elif self.kind == "line":
            xs = (np.arange(n) - (n - 1) / 2.0) * self.spacing
            local = np.column_stack([xs, np.zeros(n)])
        else:  # circle: angles 2πk/n (SPEC §4), offset by the rotation
            angles = 2.0 * np.pi * np.arange(n) / n
            local = self.radius * np.column_stack([np.cos(angles), np.sin(angles)])
        return local @ rot.T + np.asarray(self.center, dtype=float)


@dataclass(frozen=True)
class Obstacle:
    """A disc obstacle, optionally moving at constant velocity."""

    center: tuple[float, float]  # m
    radius: float  # m
    velocity: tuple[float, float] = (0.0, 0.0)  # m/s


@dataclass(frozen=True)
class RandomObstacles:
    """Obstacles sampled per run from the run's seed (SPEC §4 `obstacle`, `obstacle-blocking`)."""

    count: int = 1
    radius: float = 2.5  # m
    placement: str = "uniform"  # "uniform" | "blocking"


@dataclass(frozen=True)
class Gust:
    step: int
    velocity: tuple[float, float]  # m/s


@dataclass(frozen=True)
class Wind:
    """Unobserved wind (paper eq. 2): `velocity` from the onset on, then the gusts."""

    velocity: tuple[float, float] = (0.0, 0.0)  # m/s
    onset_step: int | None = 0
    onset_range: tuple[int, int] | None = None
    gusts: tuple[Gust, ...] = ()


@dataclass(frozen=True)
class Limits:
    tau: float = 0.2  # s, planning interval
    speed_levels: tuple[float, ...] = (0.0, 0.75, 1.5, 2.0)  # m/s
    d_uav: float = 1.5  # m, minimum inter-UAV separation
    d_obs: float = 1.0  # m, obstacle clearance margin

    @property
    def s_max(self) -> float:
        return max(self.speed_levels)


@dataclass(frozen=True)
class RunSettings:
    max_steps: int = 500
    arrival_tolerance: float = 0.25  # m
    collision_distance: float = 0.5  # m


@dataclass(frozen=True)
class PlannerSettings:
    """The `[planner]` table: ES settings (SPEC §2) and the problem's options (SPEC §1)."""

    es: ESConfig = field(default_factory=ESConfig)
    collision_check: str = "swept"  # "swept" | "endpoint"
    penalty_weight: float = 1.0  # w_p
    delta: float = 1.0  # m, buffer margin of the warning penalty
    budget: Budget | None = None  # None: one planning interval of wall clock
    fallback: bool = True  # ours: try a fixed safe set when the ES ends infeasible
    disturbance_observer: bool = True  # ours: the fallback predicts the drift seen last step
    preset: str = "paper"  # "paper": the ES of SPEC §2; "fast": eospp.coevolution (ours)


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
class Scenario:
    name: str
    description: str = ""
    bounds: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 60.0), (0.0, 60.0))
    start: Formation = Formation(kind="grid")
    target: Formation = Formation(kind="circle")
    limits: Limits = Limits()
    obstacles: tuple[Obstacle, ...] = ()
    random_obstacles: RandomObstacles | None = None
    wind: Wind | None = None
    run: RunSettings = RunSettings()
    planner: PlannerSettings = PlannerSettings()
    faults: Faults = Faults()
    # "hungarian": SPEC §1's assignment; "fixed": UAV i flies to target point i, as in the
    # swap benchmarks of ORCA and CBF papers (a min-sum assignment never makes groups swap)
    assignment: str = "hungarian"

    @property
    def size(self) -> int:
        return len(self.start_positions())

    def start_positions(self) -> np.ndarray:
        """(N, 2) float, m."""
        return self.start.positions()

    def target_positions(self) -> np.ndarray:
        """(N, 2) float, m."""
        return self.target.positions(self.start.size())

    def with_planner(self, **changes: Any) -> Scenario:
        """A copy with planner settings changed (e.g. `collision_check="endpoint"`)."""
        return replace(self, planner=replace(self.planner, **changes))

    def instantiate(self, rng: np.random.Generator) -> Instance:
        """Resolve the scenario's randomness into the concrete world of one run."""
        start = self.start_positions()
        targets = self.target_positions()
        centers = [o.center for o in self.obstacles]
        radii = [o.radius for o in self.obstacles]
        velocities = [o.velocity for o in self.obstacles]
        if self.random_obstacles is not None and self.random_obstacles.count > 0:
            for center in _sample_obstacles(self, start, targets, rng):
                centers.append(center)
                radii.append(self.random_obstacles.radius)
                velocities.append((0.0, 0.0))
        wind_changes: list[tuple[int, tuple[float, float]]] = []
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
            obstacle_centers=np.array(centers, dtype=float).reshape(-1, 2),
            obstacle_radii=np.array(radii, dtype=float),
            obstacle_velocities=np.array(velocities, dtype=float).reshape(-1, 2),
            wind_onset=onset,
            wind_changes=tuple(wind_changes),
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
    wind_changes: tuple[tuple[int, tuple[float, float]], ...]  # (step, velocity) sorted

    def obstacles_at(self, step: int) -> np.ndarray:
        """Obstacle centres at the start of `step`: (M, 2) float, m."""
        tau = self.scenario.limits.tau
        return self.obstacle_centers + self.obstacle_velocities * (tau * step)

    def wind_at(self, step: int) -> np.ndarray:
        """Wind velocity during `step`: (2,) float, m/s (zero before the onset)."""
        current = (0.0, 0.0)
        for change_step, velocity in self.wind_changes:
            if change_step <= step:
                current = velocity
            else:
                break
        return np.array(current, dtype=float)


def _sample_obstacles(
    scenario: Scenario, start: np.ndarray, targets: np.ndarray, rng: np.random.Generator
) -> list[tuple[float, float]]:
    """Random obstacle centres, resampled while too close to a start or target point."""
    spec = scenario.random_obstacles
    assert spec is not None
    keep_out = spec.radius + scenario.limits.d_obs + scenario.planner.delta
    points = np.vstack([start, targets])
    (x0, x1), (y0, y1) = scenario.bounds
    assigned = targets[assign_targets(start, targets)]
    centers: list[tuple[float, float]] = []
    for k in range(spec.count):
        for _ in range(10_000):
            if spec.placement == "blocking":
                i = int(rng.integers(len(start)))
                frac = rng.uniform(0.3, 0.7)
                c = start[i] + frac * (assigned[i] - start[i])
            else:
                c = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if np.min(np.linalg.norm(points - c, axis=1)) >= keep_out:
                centers.append((float(c[0]), float(c[1])))
                break
        else:
            raise ScenarioError(
                f"random_obstacles: could not place obstacle {k + 1} at least {keep_out:g} m "
                "from every start and target point in 10000 tries"
            )
    return centers


# --------------------------------------------------------------------------- reading


class _Table:
    """Reads one TOML table with a dotted path for messages; rejects unknown keys."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: must be a table, got {_kind(data)}")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def _field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str) -> Any:
        self.used.add(key)
        return self.data[key]

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonneg: bool = False, required: bool = False) -> float:
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        return _number(self.raw(key), self._field(key), positive=positive, nonneg=nonneg)

    def integer(self, key: str, default: int | None = None, *, minimum: int | None = None,
                required: bool = False) -> int:
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        value = self.raw(key)
        name = self._field(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{name}: must be an integer, got {_kind(value)}")
        if minimum is not None and value < minimum:
            raise ScenarioError(f"{name}: must be >= {minimum}, got {value}")
        if value > MAX_COUNT:
            raise ScenarioError(f"{name}: must be <= {MAX_COUNT:g}, got {value}")
        return value

    def string(self, key: str, default: str | None = None, *,
               choices: tuple[str, ...] | None = None) -> str:
        if key not in self.data:
            if default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        value = self.raw(key)
        name = self._field(key)
        if not isinstance(value, str):
            raise ScenarioError(f"{name}: must be a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            raise ScenarioError(f"{name}: must be one of {', '.join(choices)}, got {value!r}")
        return value

    def vector(self, key: str, default: tuple[float, float] | None = None, *,
               required: bool = False) -> tuple[float, float]:
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        return _vector(self.raw(key), self._field(key))

    def table(self, key: str) -> _Table | None:
        if key not in self.data:
            return None
        return _Table(self.raw(key), self._field(key))

    def tables(self, key: str) -> list[_Table]:
        if key not in self.data:
            return []
        value = self.raw(key)
        name = self._field(key)
        if not isinstance(value, list):
            raise ScenarioError(f"{name}: must be an array of tables, got {_kind(value)}")
        return [_Table(item, f"{name}[{i}]") for i, item in enumerate(value)]

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(f"{self._field(unknown[0])}: unknown key")


def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def _number(value: Any, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{name}: must be a number, got {_kind(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{name}: must be finite, got {value}")
    if abs(value) > MAX_MAGNITUDE:
        raise ScenarioError(f"{name}: must be at most {MAX_MAGNITUDE:g} in magnitude, "
                            f"got {value:g}")
    if positive and value <= 0.0:
        raise ScenarioError(f"{name}: must be > 0, got {value:g}")
    if nonneg and value < 0.0:
        raise ScenarioError(f"{name}: must be >= 0, got {value:g}")
    return value


def _vector(value: Any, name: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"{name}: must be an array of two numbers [x, y]")
    return (_number(value[0], f"{name}[0]"), _number(value[1], f"{name}[1]"))


_FORMATION_KEYS = {
    "grid": ("rows", "cols", "spacing", "center", "rotation"),
    "circle": ("radius", "center", "count", "rotation"),
    "line": ("count", "spacing", "center", "rotation"),
    "points": ("points",),
}


def _formation(t: _Table) -> Formation:
    kind = t.string("kind", choices=tuple(_FORMATION_KEYS))
    allowed = set(_FORMATION_KEYS[kind]) | {"kind"}
    for key in t.data:
        if key not in allowed:
            raise ScenarioError(f"{t._field(key)}: unknown key for kind = {kind!r}")
    base = Formation(kind=kind)
    if kind == "points":
        if not t.has("points"):
            raise ScenarioError(f"{t._field('points')}: missing")
        raw = t.raw("points")
        if not isinstance(raw, list) or not raw:
            raise ScenarioError(f"{t._field('points')}: must be a non-empty array of [x, y]")
        pts = tuple(_vector(p, f"{t._field('points')}[{i}]") for i, p in enumerate(raw))
        return replace(base, points=pts)
    count = t.integer("count", 0, minimum=1) if t.has("count") else None
    if kind in ("line", "circle") and count is None and t.path.endswith("start"):
        raise ScenarioError(f"{t._field('count')}: missing")
    return replace(
        base,
        center=t.vector("center", base.center),
        rows=t.integer("rows", base.rows, minimum=1),
        cols=t.integer("cols", base.cols, minimum=1),
        spacing=t.number("spacing", base.spacing, positive=True),
        radius=t.number("radius", base.radius, positive=True),
        count=count,
        rotation=t.number("rotation", base.rotation),
    )


def _planner(t: _Table) -> PlannerSettings:
    d = PlannerSettings()
    es = ESConfig(
        mu=t.integer("mu", d.es.mu, minimum=1),
        lam=t.integer("lambda", d.es.lam, minimum=1),
        tournament_size=t.integer("tournament_size", d.es.tournament_size, minimum=1),
        crossover_rate=t.number("crossover_rate", d.es.crossover_rate, nonneg=True),
        mutation_rate=t.number("mutation_rate", d.es.mutation_rate, nonneg=True),
        arithmetic_weight=t.number("arithmetic_weight", d.es.arithmetic_weight, nonneg=True),
        sigma0=t.number("sigma0", d.es.sigma0, positive=True),
        zeta0=t.number("zeta0", d.es.zeta0, positive=True),
    )
    for key in ("crossover_rate", "mutation_rate", "arithmetic_weight"):
        if getattr(es, key) > 1.0:
            raise ScenarioError(f"{t._field(key)}: must be <= 1, got {getattr(es, key):g}")
    if es.lam < es.mu:
        raise ScenarioError(f"{t._field('lambda')}: (mu, lambda) survival needs lambda >= mu")
    budget = None
    if t.has("budget_ms") or t.has("generations") or t.has("evaluations"):
        budget = Budget(
            seconds=t.number("budget_ms", positive=True) / 1000.0 if t.has("budget_ms") else None,
            generations=t.integer("generations", minimum=0) if t.has("generations") else None,
            evaluations=(t.integer("evaluations", minimum=es.mu) if t.has("evaluations")
                         else None),
        )
    return PlannerSettings(
        es=es,
        collision_check=t.string("collision_check", d.collision_check,
                                 choices=("swept", "endpoint")),
        penalty_weight=t.number("penalty_weight", d.penalty_weight, nonneg=True),
        delta=t.number("delta", d.delta, nonneg=True),
        fallback=_boolean(t, "fallback", d.fallback),
        disturbance_observer=_boolean(t, "disturbance_observer", d.disturbance_observer),
        preset=t.string("preset", d.preset, choices=PRESETS),
        budget=budget,
    )


def _boolean(t: _Table, key: str, default: bool) -> bool:
    if not t.has(key):
        return default
    value = t.raw(key)
    if not isinstance(value, bool):
        raise ScenarioError(f"{t._field(key)}: must be true or false, got {_kind(value)}")
    return value


def _wind(t: _Table) -> Wind:
    velocity = t.vector("velocity", required=True)
    onset_step: int | None = None
    onset_range = None
    if t.has("onset_step") and t.has("onset_range"):
        raise ScenarioError(f"{t._field('onset_range')}: give onset_step or onset_range, not both")
    if t.has("onset_range"):
        raw = t.raw("onset_range")
        name = t._field("onset_range")
        if (not isinstance(raw, list) or len(raw) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) for v in raw)):
            raise ScenarioError(f"{name}: must be an array of two integers [first, last]")
        if raw[0] < 0 or raw[1] < raw[0] or raw[1] > MAX_COUNT:
            raise ScenarioError(f"{name}: must satisfy 0 <= first <= last <= {MAX_COUNT:g}, "
                                f"got {raw}")
        onset_range = (raw[0], raw[1])
    else:
        onset_step = t.integer("onset_step", 0, minimum=0)
    gusts = []
    for g in t.tables("gusts"):
        gusts.append(Gust(step=g.integer("step", minimum=0, required=True),
                          velocity=g.vector("velocity", required=True)))
        g.finish()
    return Wind(velocity=velocity, onset_step=onset_step, onset_range=onset_range,
                gusts=tuple(gusts))


def _faults(t: _Table) -> Faults:
    dropouts = []
    for d in t.tables("dropouts"):
        dropouts.append(Dropout(uav=d.integer("uav", minimum=0, required=True),
                                step=d.integer("step", minimum=0, required=True)))
        d.finish()
    sensing = t.number("sensing_range", positive=True) if t.has("sensing_range") else None
    return Faults(position_noise=t.number("position_noise", 0.0, nonneg=True),
                  sensing_range=sensing, dropouts=tuple(dropouts))


def scenario_from_dict(data: dict[str, Any], default_name: str = "scenario") -> Scenario:
    """Build and validate a scenario from parsed TOML; raises `ScenarioError`."""
    top = _Table(data, "")
    name = top.string("name", default_name)
    description = top.string("description", "")

    bounds = Scenario.bounds
    ws = top.table("workspace")
    if ws is not None:
        if ws.has("bounds"):
            raw = ws.raw("bounds")
            if not isinstance(raw, list) or len(raw) != 2:
                raise ScenarioError("workspace.bounds: must be [[xmin, xmax], [ymin, ymax]]")
            bx = _vector(raw[0], "workspace.bounds[0]")
            by = _vector(raw[1], "workspace.bounds[1]")
            for axis, (lo, hi) in (("0", bx), ("1", by)):
                if hi <= lo:
                    raise ScenarioError(f"workspace.bounds[{axis}]: max must be > min, "
                                        f"got [{lo:g}, {hi:g}]")
            bounds = (bx, by)
        ws.finish()

    start, target = Scenario.start, Scenario.target
    assignment = Scenario.assignment
    sw = top.table("swarm")
    if sw is not None:
        st = sw.table("start")
        if st is not None:
            start = _formation(st)
        tt = sw.table("target")
        if tt is not None:
            target = _formation(tt)
        assignment = sw.string("assignment", "hungarian", choices=("hungarian", "fixed"))
        sw.finish()

    limits = Limits()
    lt = top.table("limits")
    if lt is not None:
        levels = limits.speed_levels
        if lt.has("speed_levels"):
            raw = lt.raw("speed_levels")
            if not isinstance(raw, list) or len(raw) < 2:
                raise ScenarioError("limits.speed_levels: must be an array of at least 2 speeds")
            levels = tuple(_number(v, f"limits.speed_levels[{i}]", nonneg=True)
                           for i, v in enumerate(raw))
            if any(b <= a for a, b in itertools.pairwise(levels)):
                raise ScenarioError("limits.speed_levels: must be strictly increasing")
            if levels[0] != 0.0:
                raise ScenarioError("limits.speed_levels: the first level must be 0 (hover), "
                                    f"got {levels[0]:g}")
        limits = Limits(
            tau=lt.number("tau", limits.tau, positive=True),
            speed_levels=levels,
            d_uav=lt.number("d_uav", limits.d_uav, positive=True),
            d_obs=lt.number("d_obs", limits.d_obs, positive=True),
        )
        if not limits.s_max * limits.tau > 1e-9:
            raise ScenarioError("limits.speed_levels: the top speed times tau must exceed "
                                f"1e-9 m (a UAV must be able to move), got "
                                f"{limits.s_max * limits.tau:g}")
        lt.finish()

    obstacles = []
    for o in top.tables("obstacles"):
        obstacles.append(Obstacle(center=o.vector("center", required=True),
                                  radius=o.number("radius", positive=True, required=True),
                                  velocity=o.vector("velocity", (0.0, 0.0))))
        o.finish()

    random_obstacles = None
    ro = top.table("random_obstacles")
    if ro is not None:
        d = RandomObstacles()
        random_obstacles = RandomObstacles(
            count=ro.integer("count", d.count, minimum=0),  # at most MAX_RANDOM_OBSTACLES
            radius=ro.number("radius", d.radius, positive=True),
            placement=ro.string("placement", d.placement, choices=("uniform", "blocking")),
        )
        ro.finish()

    wind = None
    wt = top.table("wind")
    if wt is not None:
        wind = _wind(wt)
        wt.finish()

    run = RunSettings()
    rt = top.table("run")
    if rt is not None:
        run = RunSettings(
            max_steps=rt.integer("max_steps", run.max_steps, minimum=1),
            arrival_tolerance=rt.number("arrival_tolerance", run.arrival_tolerance,
                                        positive=True),
            collision_distance=rt.number("collision_distance", run.collision_distance,
                                         positive=True),
        )
        rt.finish()

    planner = PlannerSettings()
    pt = top.table("planner")
    if pt is not None:
        planner = _planner(pt)
        pt.finish()

    faults = Faults()
    ft = top.table("faults")
    if ft is not None:
        faults = _faults(ft)
        ft.finish()
    top.finish()

    scenario = Scenario(name=name, description=description, bounds=bounds, start=start,
                        target=target, limits=limits, obstacles=tuple(obstacles),
                        random_obstacles=random_obstacles, wind=wind, run=run,
                        planner=planner, faults=faults, assignment=assignment)
    _check_geometry(scenario)
    return scenario


def _check_geometry(s: Scenario) -> None:
    """The cross-field checks of SPEC §7: sizes, separation, workspace, clearance."""
    for label, formation in (("swarm.start", s.start), ("swarm.target", s.target)):
        if (formation.size() or 0) > MAX_UAVS:
            raise ScenarioError(f"{label}: {formation.size()} points, more than the "
                                f"{MAX_UAVS} eospp supports")
    if s.random_obstacles is not None and s.random_obstacles.count > MAX_RANDOM_OBSTACLES:
        raise ScenarioError(f"random_obstacles.count: must be <= {MAX_RANDOM_OBSTACLES}, "
                            f"got {s.random_obstacles.count}")
    es = s.planner.es
    for key, value in (("mu", es.mu), ("lambda", es.lam), ("tournament_size",
                                                            es.tournament_size)):
        if value > MAX_ES_SIZE:
            raise ScenarioError(f"planner.{key}: must be <= {MAX_ES_SIZE}, got {value}")
    start = s.start_positions()
    n = len(start)
    if s.target.size() is not None and s.target.size() != n:
        raise ScenarioError(f"swarm.target: has {s.target.size()} points but swarm.start "
                            f"has {n}")
    targets = s.target_positions()
    (x0, x1), (y0, y1) = s.bounds
    for label, pts in (("swarm.start", start), ("swarm.target", targets)):
        outside = (pts[:, 0] < x0) | (pts[:, 0] > x1) | (pts[:, 1] < y0) | (pts[:, 1] > y1)
        if outside.any():
            i = int(np.argmax(outside))
            raise ScenarioError(f"{label}: point {i} ({pts[i, 0]:g}, {pts[i, 1]:g}) lies "
                                "outside workspace.bounds")
        if n > 2000:  # dense pairs would need n² memory: nearest neighbours instead
            from scipy.spatial import cKDTree

            near, idx = cKDTree(pts).query(pts, k=2)
            i = int(np.argmin(near[:, 1]))
            if near[i, 1] < s.limits.d_uav - 1e-9:
                raise ScenarioError(f"{label}: points {i} and {idx[i, 1]} are "
                                    f"{near[i, 1]:.3g} m apart, closer than limits.d_uav = "
                                    f"{s.limits.d_uav:g}")
        elif n > 1:
            diff = pts[:, None, :] - pts[None, :, :]
            dist = np.sqrt((diff**2).sum(-1)) + np.diag(np.full(n, np.inf))
            if dist.min() < s.limits.d_uav - 1e-9:
                i, j = np.unravel_index(np.argmin(dist), dist.shape)
                raise ScenarioError(f"{label}: points {i} and {j} are {dist[i, j]:.3g} m apart, "
                                    f"closer than limits.d_uav = {s.limits.d_uav:g}")
        for k, o in enumerate(s.obstacles):
            gap = np.linalg.norm(pts - np.asarray(o.center), axis=1)
            need = o.radius + s.limits.d_obs
            if gap.min() < need:
                i = int(np.argmin(gap))
                raise ScenarioError(f"{label}: point {i} lies within obstacles[{k}]'s "
                                    f"clearance disk ({gap[i]:.3g} m from its centre, "
                                    f"need {need:g})")
    for k, d in enumerate(s.faults.dropouts):
        if d.uav >= n:
            raise ScenarioError(f"faults.dropouts[{k}].uav: must be < swarm size {n}, "
                                f"got {d.uav}")


# --------------------------------------------------------------------------- files


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file; raises `ScenarioError` naming the problem."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{p}: not a UTF-8 text file") from None
    return parse_scenario(text, default_name=p.stem, source=str(p))


def parse_scenario(text: str, default_name: str = "scenario", source: str = "<string>"
                   ) -> Scenario:
    """Parse scenario TOML text; raises `ScenarioError`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML ({exc})") from None
    return scenario_from_dict(data, default_name=default_name)


def builtin_names() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    files = resources.files(BUILTIN_PACKAGE).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    if name not in builtin_names():
        raise ScenarioError(f"--scenario: unknown scenario {name!r} (built-ins: "
                            f"{', '.join(builtin_names())})")
    return resources.files(BUILTIN_PACKAGE).joinpath(f"{name}.toml").read_text("utf-8")


def builtin_scenario(name: str) -> Scenario:
    """A built-in scenario by name (`calm`, `obstacle`, `obstacle-blocking`, `wind`, …)."""
    return parse_scenario(builtin_text(name), default_name=name, source=f"{name}.toml")
