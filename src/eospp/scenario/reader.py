"""Reading scenario files (docs/model.md, Interfaces): TOML to a validated `Scenario`.

Every key has the paper's value as its default and unknown keys are rejected. A bad file is
rejected with one `ScenarioError` naming the field and the problem.

A workspace with three rows makes the scenario 3D: every point, velocity and
wind is then [x, y, z], and the tables that differ take the dimension `dims` from the
workspace, which is read first.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Callable
from dataclasses import replace
from typing import Any, TypeVar

import numpy as np

from eospp.comms.model import Comms
from eospp.geometry.distance import cylinder_distance
from eospp.observation import MAX_MAGNITUDE, Limits, check_limits, required_separation
from eospp.optimizers.budget import Budget
from eospp.optimizers.es import ESConfig
from eospp.planners.settings import PlannerSettings, Preset
from eospp.planners.variants import MAX_ES_SIZE, MAX_HORIZON
from eospp.problem.assignment import AssignmentRule
from eospp.problem.dynamics import Dynamics, braking_problem
from eospp.problem.step import CollisionCheck
from eospp.scenario.errors import ScenarioError
from eospp.scenario.formations import Formation
from eospp.scenario.model import (
    Dropout,
    Faults,
    Gust,
    Landing,
    Obstacle,
    ObstacleKind,
    PlantKind,
    PlantSettings,
    RandomObstacles,
    RunSettings,
    Scenario,
    ShowSettings,
    Takeoff,
    UAVClass,
    Waypoint,
    Wind,
    show_dynamics,
)

T = TypeVar("T")

MAX_COUNT = 10**9  # any integer in a file (steps, sizes, indices)
MAX_UAVS = 20_000  # swarm size the loader accepts: a record-size show (16,000 drones) and
# some room; what more needs is stated when a file asks for it (`estimated_memory_mb`)
BASE_MB = 220.0  # MB, a planning process before any swarm (numpy, scipy, numba's kernels)
UAV_MB = 0.015  # MB a UAV: the planner's and the world's per-UAV state (10,000 UAVs: 345 MB
# peak over 3 offline steps, `benchmarks/scale_record.py`)
UAV_STEP_MB = 1.2e-4  # MB a UAV and a recorded step: positions, controls, separations
MAX_RANDOM_OBSTACLES = 10_000
NEEDS_3D = "only in a 3D workspace (three rows in workspace.bounds)"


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

    def point(self, key: str, dims: int, default: tuple[float, ...] | None = None, *,
              required: bool = False) -> tuple[float, ...]:
        """A point or velocity with `dims` components: [x, y] or [x, y, z]."""
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        return _point(self.raw(key), self._field(key), dims)

    def table(self, key: str) -> _Table | None:
        if key not in self.data:
            return None
        return _Table(self.raw(key), self._field(key))

    def optional(self, key: str, parse: Callable[[_Table], T], default: T) -> T:
        """The optional sub-table `key` read by `parse`, its unknown keys rejected; `default`
        when the table is absent."""
        sub = self.table(key)
        if sub is None:
            return default
        value = parse(sub)
        sub.finish()
        return value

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


def _point(value: Any, name: str, dims: int) -> tuple[float, ...]:
    """[x, y] in 2D (`_vector`), [x, y, z] in 3D."""
    if dims == 2:
        return _vector(value, name)
    if not isinstance(value, list):
        raise ScenarioError(f"{name}: must be an array of three numbers [x, y, z]")
    if len(value) != 3:
        raise ScenarioError(f"{name}: must have 3 numbers in a 3D workspace, got {len(value)}")
    return tuple(_number(v, f"{name}[{i}]") for i, v in enumerate(value))


_FORMATION_KEYS = {
    "grid": ("rows", "cols", "spacing", "center", "rotation"),
    "circle": ("radius", "center", "count", "rotation"),
    "line": ("count", "spacing", "center", "rotation"),
    "points": ("points",),
    "sphere": ("radius", "center", "count", "rotation"),  # 3D only
}
_FORMATION_KEYS_3D = {"grid": ("layers",)}  # keys only a 3D workspace allows


def _formation(t: _Table, *, needs_count: bool, dims: int = 2) -> Formation:
    """A formation table; `needs_count`: a line, circle or sphere must say how many points
    (a start formation; a target formation follows the swarm size). In 3D (`dims` = 3)
    every point and the centre are [x, y, z], and the centre is required."""
    kind = t.string("kind", choices=tuple(_FORMATION_KEYS))
    if kind == "sphere" and dims != 3:
        raise ScenarioError(f"{t._field('kind')}: 'sphere' is {NEEDS_3D}")
    allowed = set(_FORMATION_KEYS[kind]) | {"kind"}
    extra = set(_FORMATION_KEYS_3D.get(kind, ()))
    for key in t.data:
        if key in extra and dims != 3:
            raise ScenarioError(f"{t._field(key)}: {NEEDS_3D}")
        if key not in allowed | extra:
            raise ScenarioError(f"{t._field(key)}: unknown key for kind = {kind!r}")
    base = Formation(kind=kind)
    if kind == "points":
        if not t.has("points"):
            raise ScenarioError(f"{t._field('points')}: missing")
        raw = t.raw("points")
        shape = "[x, y, z]" if dims == 3 else "[x, y]"
        if not isinstance(raw, list) or not raw:
            raise ScenarioError(f"{t._field('points')}: must be a non-empty array of {shape}")
        pts = tuple(_point(p, f"{t._field('points')}[{i}]", dims) for i, p in enumerate(raw))
        return replace(base, points=pts)
    count = t.integer("count", 0, minimum=1) if t.has("count") else None
    if kind in ("line", "circle", "sphere") and count is None and needs_count:
        why = " (a sphere start formation needs count)" if kind == "sphere" else ""
        raise ScenarioError(f"{t._field('count')}: missing{why}")
    if dims == 3 and not t.has("center"):
        raise ScenarioError(f"{t._field('center')}: missing (a 3D workspace needs "
                            "center = [x, y, z])")
    return replace(
        base,
        center=t.point("center", dims, base.center),
        rows=t.integer("rows", base.rows, minimum=1),
        cols=t.integer("cols", base.cols, minimum=1),
        spacing=t.number("spacing", base.spacing, positive=True),
        radius=t.number("radius", base.radius, positive=True),
        count=count,
        rotation=t.number("rotation", base.rotation),
        layers=t.integer("layers", base.layers, minimum=1),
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
                                 choices=tuple(CollisionCheck)),
        penalty_weight=t.number("penalty_weight", d.penalty_weight, nonneg=True),
        delta=t.number("delta", d.delta, nonneg=True),
        fallback=_boolean(t, "fallback", d.fallback),
        disturbance_observer=_boolean(t, "disturbance_observer", d.disturbance_observer),
        preset=t.string("preset", d.preset, choices=tuple(Preset)),
        horizon=_horizon(t, d.horizon),
        budget=budget,
    )


def _horizon(t: _Table, default: int) -> int:
    value = t.integer("horizon", default, minimum=1)
    if value > MAX_HORIZON:
        raise ScenarioError(f"{t._field('horizon')}: must be <= {MAX_HORIZON} steps, got "
                            f"{value}")
    return value


def _boolean(t: _Table, key: str, default: bool) -> bool:
    if not t.has(key):
        return default
    value = t.raw(key)
    if not isinstance(value, bool):
        raise ScenarioError(f"{t._field(key)}: must be true or false, got {_kind(value)}")
    return value


def _wind(t: _Table, dims: int = 2) -> Wind:
    velocity = t.point("velocity", dims, required=True)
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
    gusts = _each(t.tables("gusts"), lambda g: Gust(
        step=g.integer("step", minimum=0, required=True),
        velocity=g.point("velocity", dims, required=True)))
    return Wind(velocity=velocity, onset_step=onset_step, onset_range=onset_range,
                gusts=gusts)


def _comms(t: _Table) -> Comms:
    """`[comms]`: a `preset` (default ideal) and any of its fields overridden."""
    from eospp.comms.model import CommsPreset, comms_preset

    base = comms_preset(t.string("preset", CommsPreset.IDEAL, choices=tuple(CommsPreset)))
    values: dict[str, Any] = {}
    for key in ("rate", "range", "delay", "jitter", "loss", "forget"):
        if t.has(key):
            values[key] = t.number(key, nonneg=key in ("delay", "jitter", "loss"),
                                   positive=key in ("rate", "range", "forget"))
    values["reorder"] = _boolean(t, "reorder", base.reorder)
    try:
        return replace(base, **values)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def _faults(t: _Table) -> Faults:
    dropouts = _each(t.tables("dropouts"), lambda d: Dropout(
        uav=d.integer("uav", minimum=0, required=True),
        step=d.integer("step", minimum=0, required=True)))
    sensing = t.number("sensing_range", positive=True) if t.has("sensing_range") else None
    return Faults(position_noise=t.number("position_noise", 0.0, nonneg=True),
                  sensing_range=sensing, dropouts=dropouts)


def _workspace(t: _Table) -> tuple[tuple[float, float], ...]:
    """[[xmin, xmax], [ymin, ymax]], or with a third row [zmin, zmax]: a 3D workspace."""
    if not t.has("bounds"):
        return Scenario.bounds
    raw = t.raw("bounds")
    if not isinstance(raw, list) or len(raw) not in (2, 3):
        raise ScenarioError("workspace.bounds: must be [[xmin, xmax], [ymin, ymax]], or with "
                            "a third row [zmin, zmax] for 3D")
    rows = tuple(_vector(row, f"workspace.bounds[{axis}]") for axis, row in enumerate(raw))
    for axis, (lo, hi) in enumerate(rows):
        if hi <= lo:
            raise ScenarioError(f"workspace.bounds[{axis}]: max must be > min, "
                                f"got [{lo:g}, {hi:g}]")
    return rows


def _swarm(t: _Table, dims: int = 2
           ) -> tuple[Formation, Formation, AssignmentRule, tuple[UAVClass, ...],
                      tuple[Waypoint, ...]]:
    start = t.optional("start", lambda f: _formation(f, needs_count=True, dims=dims),
                       Scenario.start)
    waypoints = _each(t.tables("waypoints"), lambda w: _waypoint(w, dims))
    if waypoints and t.has("target"):
        raise ScenarioError("swarm.waypoints: give target or waypoints, not both (the first "
                            "waypoint is the first target)")
    if t.has("waypoints") and not waypoints:
        raise ScenarioError("swarm.waypoints: must list at least one formation")
    target = waypoints[0].formation if waypoints else t.optional(
        "target", lambda f: _formation(f, needs_count=False, dims=dims), Scenario.target)
    assignment = t.string("assignment", Scenario.assignment, choices=tuple(AssignmentRule))
    classes = _each(t.tables("classes"), lambda c: _uav_class(c, dims))
    return start, target, AssignmentRule(assignment), classes, waypoints


def _waypoint(t: _Table, dims: int = 2) -> Waypoint:
    """One `[[swarm.waypoints]]` table: a formation table as for `target`, plus `hold` (s)
    and its light, `color = "#rrggbb"` or `colors = ["#rrggbb", ...]` (one a point)."""
    hold = t.number("hold", 0.0, nonneg=True)
    if t.has("color") and t.has("colors"):
        raise ScenarioError(f"{t.path}: give color or colors, not both")
    if t.has("color"):
        colors: tuple[str, ...] = (_color(t.raw("color"), f"{t.path}.color"),)
    elif t.has("colors"):
        value = t.raw("colors")
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"{t.path}.colors: must be a non-empty array of \"#rrggbb\" "
                                f"strings, got {_kind(value)}")
        colors = tuple(_color(c, f"{t.path}.colors[{i}]") for i, c in enumerate(value))
    else:
        colors = ()
    light = ("hold", "color", "colors")
    rest = _Table({k: v for k, v in t.data.items() if k not in light}, t.path)
    formation = _formation(rest, needs_count=False, dims=dims)
    t.used |= rest.used
    return Waypoint(formation=formation, hold=hold, colors=colors)


def _light_table(colors: tuple[str, ...]) -> dict[str, Any]:
    """A waypoint's light keys in a file: none, `color`, or `colors`."""
    return {} if not colors else {"color": colors[0]} if len(colors) == 1 \
        else {"colors": list(colors)}


def _color(value: Any, name: str) -> str:
    """A "#rrggbb" colour (hex digits of either case), returned in lower case."""
    if not (isinstance(value, str) and len(value) == 7 and value[0] == "#"
            and all(c in "0123456789abcdefABCDEF" for c in value[1:])):
        got = repr(value) if isinstance(value, str) else _kind(value)
        raise ScenarioError(f"{name}: must be a colour \"#rrggbb\", got {got}")
    return value.lower()


def _dynamics(t: _Table, dims: int) -> Dynamics:
    turn = t.number("max_turn_rate", positive=True) if t.has("max_turn_rate") else None
    vertical = None
    if t.has("max_vertical_acceleration"):
        if dims != 3:
            raise ScenarioError(f"{t._field('max_vertical_acceleration')}: only in a 3D "
                                "workspace (a 2D UAV does not climb)")
        vertical = t.number("max_vertical_acceleration", positive=True)
    return Dynamics(max_acceleration=t.number("max_acceleration", positive=True,
                                              required=True), max_turn_rate=turn,
                    max_vertical_acceleration=vertical)


def _plant(t: _Table) -> PlantSettings:
    d = PlantSettings()

    def optional(key: str) -> float | None:
        return t.number(key, nonneg=True) if t.has(key) else None

    return PlantSettings(
        kind=PlantKind(t.string("kind", d.kind, choices=tuple(PlantKind))),
        altitude=t.number("altitude", d.altitude, positive=True),
        separation_margin=optional("separation_margin"),
        clearance_margin=optional("clearance_margin"),
        max_acceleration=(t.number("max_acceleration", positive=True)
                          if t.has("max_acceleration") else None),
    )



def _show(t: _Table, dims: int) -> ShowSettings:
    """The `[show]` table: the show limits, a 2-D show's altitude, the show clock's start,
    and (3D) `[show.takeoff]` and `landing` ("homes" or a `[show.landing]` grid)."""
    d = ShowSettings()
    limits = {key: t.number(key, getattr(d, key), positive=True)
              for key in ("min_distance", "max_horizontal_speed", "max_vertical_speed",
                          "max_acceleration")}
    altitude = None
    if t.has("altitude"):
        if dims != 2:
            raise ScenarioError(f"{t._field('altitude')}: only in a 2D workspace (a 3D show "
                                "flies its own z)")
        altitude = t.number("altitude", positive=True)
    takeoff = landing = None
    if t.has("takeoff"):
        if dims != 3:
            raise ScenarioError(f"{t._field('takeoff')}: {NEEDS_3D}")
        takeoff = t.optional("takeoff", _takeoff, None)
    if t.has("landing"):
        if takeoff is None:
            raise ScenarioError(f"{t._field('landing')}: needs show.takeoff (a landing flies "
                                "down from the take-off altitude)")
        if isinstance(t.data["landing"], str):
            t.string("landing", choices=("homes",))
            landing = Landing()
        else:
            landing = t.optional("landing", _landing, None)
    return ShowSettings(**limits, altitude=altitude,
                        start_time=t.number("start_time", d.start_time, nonneg=True),
                        takeoff=takeoff, landing=landing)


def _ground_grid(t: _Table) -> dict[str, Any]:
    """rows, cols, spacing, center [x, y] and rotation of a grid on the ground."""
    rows = t.integer("rows", minimum=1, required=True)
    cols = t.integer("cols", minimum=1, required=True)
    if rows * cols > MAX_UAVS:
        raise ScenarioError(f"{t.path}: {rows * cols} points, more than the {MAX_UAVS} "
                            "eospp supports")
    return {"rows": rows, "cols": cols,
            "spacing": t.number("spacing", positive=True, required=True),
            "center": t.point("center", 2, required=True),
            "rotation": t.number("rotation", 0.0)}


def _takeoff(t: _Table) -> Takeoff:
    grid = _ground_grid(t)
    return Takeoff(**grid, altitude=t.number("altitude", Takeoff.altitude, positive=True))


def _landing(t: _Table) -> Landing:
    return Landing(homes=False, **_ground_grid(t))


def _check_show(s: Scenario, n: int) -> None:
    """A show's take-off and landing grids: a home for every drone, and the same number of
    landing points."""
    show = s.show
    if show is None or show.takeoff is None:
        return
    landing = show.landing
    if landing is not None and not landing.homes and landing.rows * landing.cols != n:
        raise ScenarioError(f"show.landing: {landing.rows * landing.cols} landing points but "
                            f"show.takeoff has {n} homes (one each)")


def _leg_labels(s: Scenario) -> list[str]:
    """The field each of `Scenario.leg_positions` comes from, for messages."""
    labels = [f"swarm.waypoints[{k}]" for k in range(len(s.waypoints))] or ["swarm.target"]
    if s.show is None or s.show.takeoff is None:
        return labels
    landing = ["show.landing", "show.landing"] if s.show.landing is not None else []
    return ["show.takeoff.altitude", *labels, *landing]


def _uav_class(t: _Table, dims: int) -> UAVClass:
    """One `[[swarm.classes]]` table: count, radius, speed_levels, max_vertical_speed (3D)."""
    count = t.integer("count", minimum=1, required=True)
    radius = t.number("radius", positive=True, required=True)
    if not t.has("speed_levels"):
        raise ScenarioError(f"{t._field('speed_levels')}: missing")
    levels = _speed_levels(t.raw("speed_levels"), t._field("speed_levels"))
    return UAVClass(count=count, radius=radius, speed_levels=levels,
                    max_vertical_speed=_vertical_speed(t, dims))


def _vertical_speed(t: _Table, dims: int) -> float | None:
    if not t.has("max_vertical_speed"):
        return None
    if dims != 3:
        raise ScenarioError(f"{t._field('max_vertical_speed')}: {NEEDS_3D}")
    return t.number("max_vertical_speed", positive=True)


def _speed_levels(raw: Any, name: str) -> tuple[float, ...]:
    """Speed levels, m/s: at least two, the first 0 (hover), strictly increasing."""
    if not isinstance(raw, list) or len(raw) < 2:
        raise ScenarioError(f"{name}: must be an array of at least 2 speeds")
    levels = tuple(_number(v, f"{name}[{i}]", nonneg=True) for i, v in enumerate(raw))
    if any(b <= a for a, b in itertools.pairwise(levels)):
        raise ScenarioError(f"{name}: must be strictly increasing")
    if levels[0] != 0.0:
        raise ScenarioError(f"{name}: the first level must be 0 (hover), got {levels[0]:g}")
    return levels


def _limits(t: _Table, dims: int = 2) -> Limits:
    d = Limits()
    levels = d.speed_levels
    if t.has("speed_levels"):
        levels = _speed_levels(t.raw("speed_levels"), "limits.speed_levels")
    limits = Limits(
        tau=t.number("tau", d.tau, positive=True),
        speed_levels=levels,
        d_uav=t.number("d_uav", d.d_uav, positive=True),
        d_obs=t.number("d_obs", d.d_obs, positive=True),
        max_vertical_speed=_vertical_speed(t, dims),
    )
    if not limits.s_max * limits.tau > 1e-9:
        raise ScenarioError("limits.speed_levels: the top speed times tau must exceed "
                            f"1e-9 m (a UAV must be able to move), got "
                            f"{limits.s_max * limits.tau:g}")
    return limits


def _obstacle(t: _Table, dims: int = 2) -> Obstacle:
    """A disc (2D) or sphere (3D), optionally moving, or a static vertical cylinder (3D)."""
    kind = ObstacleKind(t.string("kind", ObstacleKind.SPHERE, choices=tuple(ObstacleKind)))
    if kind == ObstacleKind.SPHERE:
        if t.has("z"):
            raise ScenarioError(f"{t._field('z')}: only a cylinder has z (kind = 'cylinder')")
        return Obstacle(center=t.point("center", dims, required=True),
                        radius=t.number("radius", positive=True, required=True),
                        velocity=t.point("velocity", dims, (0.0,) * dims))
    if dims != 3:
        raise ScenarioError(f"{t._field('kind')}: 'cylinder' is {NEEDS_3D}")
    if t.has("velocity"):
        raise ScenarioError(f"{t._field('velocity')}: a cylinder is static (a moving obstacle "
                            "is kind = 'sphere')")
    if t.has("center") and isinstance(t.data["center"], list) and len(t.data["center"]) != 2:
        raise ScenarioError(f"{t._field('center')}: a cylinder's center is its axis [x, y], "
                            f"got {len(t.data['center'])} numbers")
    if not t.has("z"):
        raise ScenarioError(f"{t._field('z')}: missing (a cylinder needs z = [bottom, top])")
    center = t.point("center", 2, required=True)
    radius = t.number("radius", positive=True, required=True)
    bottom, top = _vector(t.raw("z"), t._field("z"))
    if top <= bottom:
        raise ScenarioError(f"{t._field('z')}: top must be > bottom, got [{bottom:g}, {top:g}]")
    return Obstacle(center=center, radius=radius, velocity=(0.0, 0.0, 0.0), kind=kind,
                    z=(bottom, top))


def _random_obstacles(t: _Table, dims: int = 2) -> RandomObstacles:
    d = RandomObstacles()
    placement = t.string("placement", d.placement, choices=("uniform", "blocking"))
    if placement == "blocking" and dims != 2:  # it places on the assigned paths
        raise ScenarioError(f"{t._field('placement')}: 'blocking' needs the target "
                            "assignment, which is 2D only for now; use 'uniform' in 3D")
    return RandomObstacles(
        count=t.integer("count", d.count, minimum=0),  # at most MAX_RANDOM_OBSTACLES
        radius=t.number("radius", d.radius, positive=True),
        placement=placement,
    )


def _run(t: _Table) -> RunSettings:
    d = RunSettings()
    return RunSettings(
        max_steps=t.integer("max_steps", d.max_steps, minimum=1),
        arrival_tolerance=t.number("arrival_tolerance", d.arrival_tolerance, positive=True),
        collision_distance=t.number("collision_distance", d.collision_distance,
                                    positive=True),
        offline=_boolean(t, "offline", d.offline),
    )


def _each(tables: list[_Table], parse: Callable[[_Table], T]) -> tuple[T, ...]:
    """Every table of an array of tables read by `parse`, unknown keys rejected."""
    out = []
    for t in tables:
        out.append(parse(t))
        t.finish()
    return tuple(out)


def scenario_from_dict(data: dict[str, Any], default_name: str = "scenario") -> Scenario:
    """Build and validate a scenario from parsed TOML; raises `ScenarioError`."""
    top = _Table(data, "")
    d = Scenario(name=default_name)
    name = top.string("name", default_name)
    description = top.string("description", "")
    bounds = top.optional("workspace", _workspace, d.bounds)
    dims = len(bounds)
    start, target, assignment, classes, waypoints = top.optional(
        "swarm", lambda t: _swarm(t, dims),
        (d.start, d.target, d.assignment, d.classes, d.waypoints))
    limits = top.optional("limits", lambda t: _limits(t, dims), d.limits)
    dynamics = top.optional("dynamics", lambda t: _dynamics(t, dims), None)
    if dynamics is not None:
        limits = replace(limits, dynamics=dynamics)
    show = top.optional("show", lambda t: _show(t, dims), None)
    if dynamics is None and (from_show := show_dynamics(show, limits)) is not None:
        limits = replace(limits, dynamics=from_show)
    plant = top.optional("plant", _plant, d.plant)
    if show is not None and show.altitude is not None:
        given = isinstance(data.get("plant"), dict) and "altitude" in data["plant"]
        if given and plant.altitude != show.altitude:
            raise ScenarioError(f"show.altitude: {show.altitude:g} m differs from "
                                f"plant.altitude = {plant.altitude:g} m (give one)")
        plant = replace(plant, altitude=show.altitude)
    if show is not None and show.takeoff is not None:
        swarm = data.get("swarm")
        if isinstance(swarm, dict) and "start" in swarm:
            raise ScenarioError("show.takeoff: give swarm.start or show.takeoff, not both "
                                "(the take-off grid is the start)")
        homes = show.takeoff.ground(float(bounds[2][0]))
        start = Formation(kind="points", points=tuple(tuple(float(v) for v in p)
                                                      for p in homes.tolist()))
    scenario = Scenario(
        name=name,
        description=description,
        bounds=bounds,
        start=start,
        target=target,
        assignment=assignment,
        waypoints=waypoints,
        plant=plant,
        show=show,
        limits=limits,
        obstacles=_each(top.tables("obstacles"), lambda t: _obstacle(t, dims)),
        random_obstacles=top.optional("random_obstacles", lambda t: _random_obstacles(t, dims),
                                      None),
        wind=top.optional("wind", lambda t: _wind(t, dims), None),
        run=top.optional("run", _run, d.run),
        planner=top.optional("planner", _planner, d.planner),
        faults=top.optional("faults", _faults, d.faults),
        comms=top.optional("comms", _comms, None),
        classes=tuple(c if c.max_vertical_speed is not None
                      else replace(c, max_vertical_speed=limits.max_vertical_speed)
                      for c in classes),
    )
    top.finish()
    if scenario.run.offline and scenario.planner.budget is not None:
        raise ScenarioError("run.offline: an offline run plans each step to the preset's own "
                            "stopping rule, so it takes no planner.budget_ms, generations or "
                            "evaluations")
    _check_geometry(scenario)
    return scenario


def estimated_memory_mb(n: int, steps: int) -> float:
    """Peak memory of a run of n UAVs recorded over `steps` steps, MB: the process, the
    per-UAV state, the record (the measured constants above)."""
    return BASE_MB + n * UAV_MB + n * steps * UAV_STEP_MB


def _check_geometry(s: Scenario) -> None:
    """The cross-field checks of docs/model.md, Interfaces: sizes, separation, workspace, clearance;
    in 2D and 3D, with the classes of a mixed swarm."""
    for label, formation in (("swarm.start", s.start), ("swarm.target", s.target)):
        if (size := formation.size() or 0) > MAX_UAVS:
            need = estimated_memory_mb(size, s.run.max_steps) / 1024.0
            raise ScenarioError(f"{label}: {size:,} points, more than the {MAX_UAVS:,} eospp "
                                f"accepts (a run of {size:,} UAVs over {s.run.max_steps:,} "
                                f"steps needs about {need:.1f} GB of memory)")
        if formation.dimensions != s.dimensions:  # only the 2D default can differ
            raise ScenarioError(f"{label}: missing (a 3D workspace has no default formation)")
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
    first = "show.takeoff" if s.show is not None and s.show.takeoff is not None \
        else "swarm.start"
    labels = [f"swarm.waypoints[{k}]" for k in range(len(s.waypoints))] or ["swarm.target"]
    formations = [w.formation for w in s.waypoints] or [s.target]
    for label, formation in zip(labels, formations, strict=True):
        if formation.size() is not None and formation.size() != n:
            raise ScenarioError(f"{label}: has {formation.size()} points but {first} "
                                f"has {n}")
    _check_show(s, n)
    for label, w in zip(labels, s.waypoints, strict=False):
        for i, c in enumerate(w.colors):
            _color(c, f"{label}.colors[{i}]")
        if len(w.colors) not in (0, 1, n):
            raise ScenarioError(f"{label}.colors: has {len(w.colors)} colours for {n} points "
                                "(give one a point, or one color for all)")
    _check_classes(s, n)
    _check_flight(s)
    lows, highs = np.array(s.bounds).T
    for label, pts in zip([first, *_leg_labels(s)], [start, *s.leg_positions()],
                          strict=True):
        outside = ((pts < lows) | (pts > highs)).any(axis=1)
        if outside.any():
            i = int(np.argmax(outside))
            where = ", ".join(f"{v:g}" for v in pts[i])
            raise ScenarioError(f"{label}: point {i} ({where}) lies outside workspace.bounds")
        if s.classes:
            _check_class_separation(s, label, pts)
        elif n > 2000:  # dense pairs would need n² memory: nearest neighbours instead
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
            if o.kind == ObstacleKind.CYLINDER:
                assert o.z is not None
                axis = np.array([o.center[0], o.center[1], 0.0])
                gap = cylinder_distance(pts - axis, o.radius, o.z[0], o.z[1])
                if gap.min() < s.limits.d_obs:
                    i = int(np.argmin(gap))
                    where = (f"{gap[i]:.3g} m from the cylinder" if gap[i] >= 0.0
                             else f"{-gap[i]:.3g} m inside the cylinder")
                    raise ScenarioError(f"{label}: point {i} lies within obstacles[{k}]'s "
                                        f"clearance ({where}, need {s.limits.d_obs:g} m "
                                        "outside it)")
                continue
            gap = np.linalg.norm(pts - np.asarray(o.center), axis=1)
            need = o.radius + s.limits.d_obs
            if gap.min() < need:
                i = int(np.argmin(gap))
                shape = "disk" if s.dimensions == 2 else "sphere"
                raise ScenarioError(f"{label}: point {i} lies within obstacles[{k}]'s "
                                    f"clearance {shape} ({gap[i]:.3g} m from its centre, "
                                    f"need {need:g})")
    for k, d in enumerate(s.faults.dropouts):
        if d.uav >= n:
            raise ScenarioError(f"faults.dropouts[{k}].uav: must be < swarm size {n}, "
                                f"got {d.uav}")


def _check_classes(s: Scenario, n: int) -> None:
    """The classes of a mixed swarm cover the start formation, and each can move."""
    if not s.classes:
        return
    total = sum(c.count for c in s.classes)
    if total != n:
        raise ScenarioError(f"swarm.classes: the counts sum to {total} but swarm.start has "
                            f"{n} points")
    for k, c in enumerate(s.classes):
        if not max(c.speed_levels) * s.limits.tau > 1e-9:
            raise ScenarioError(f"swarm.classes[{k}].speed_levels: the top speed times tau "
                                "must exceed 1e-9 m (a UAV must be able to move), got "
                                f"{max(c.speed_levels) * s.limits.tau:g}")


def _check_flight(s: Scenario) -> None:
    """The limits a flight needs (`observation.check_limits`: d_uav's floor, a vertical speed
    that can climb, a `[dynamics]` limit that can stop from the top speed), and the same
    stop at the `[plant]` acceleration the planner would plan with."""
    try:
        check_limits(s.limits, s.speed_table(), s.vertical_speeds())
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    accel = s.plant.max_acceleration
    if accel is not None and s.limits.dynamics is None:
        top = float(s.speed_table().max(initial=0.0))
        if (problem := braking_problem(accel, top, s.limits.tau)) is not None:
            raise ScenarioError(f"plant.max_acceleration: {problem}")


def _check_class_separation(s: Scenario, label: str, pts: np.ndarray) -> None:
    """Every pair of a mixed swarm's start points keeps r_i + r_j apart. Any UAV may be
    assigned any target point (unless assignment = "fixed"), so the target points must
    keep the separation of two UAVs of the largest class."""
    radii = s.uav_radii()
    fixed = label in ("swarm.start", "show.takeoff") or s.assignment == AssignmentRule.FIXED
    if not fixed:
        radii = np.full(len(pts), radii.max())
    from scipy.spatial import cKDTree

    reach = float(required_separation(radii.max(), radii.max()))
    pairs = cKDTree(pts).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(pts[i] - pts[j], axis=1)
    short = gap - required_separation(radii[i], radii[j])
    k = int(np.argmin(short))
    if short[k] < -1e-9:
        a, b = int(i[k]), int(j[k])
        need = required_separation(radii[a], radii[b])
        why = ("the sum of their classes' radii" if fixed else
               "twice the largest class radius: any UAV may fly to any target")
        raise ScenarioError(f"{label}: points {a} and {b} are {gap[k]:.3g} m apart, closer "
                            f"than {need:g} m, {why} (swarm.classes)")


def check_scenario(scenario: Scenario) -> None:
    """Hold a `Scenario` built or changed in code (`dataclasses.replace`) to the rules of a
    file: its tables (`scenario_tables`) are read back by `scenario_from_dict`, so every
    check has one home, the reader's. Raises `ScenarioError` (a ValueError) naming the
    field as a file's would (`run.collision_distance`, `swarm.classes`, `wind.velocity`)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: must be an eospp Scenario, got "
                            f"{type(scenario).__name__}")
    scenario_from_dict(scenario_tables(scenario), default_name="scenario")


# The Scenario fields that hold a part, the part's type and its table in a file
_PARTS = {"start": (Formation, "swarm.start"), "target": (Formation, "swarm.target"),
          "limits": (Limits, "limits"), "run": (RunSettings, "run"),
          "planner": (PlannerSettings, "planner"), "faults": (Faults, "faults"),
          "plant": (PlantSettings, "plant")}
_OPTIONAL_PARTS = {"wind": (Wind, "wind"), "comms": (Comms, "comms"),
                   "random_obstacles": (RandomObstacles, "random_obstacles"),
                   "show": (ShowSettings, "show")}
_SEQUENCES = {"obstacles": (Obstacle, "obstacles"), "classes": (UAVClass, "swarm.classes"),
              "waypoints": (Waypoint, "swarm.waypoints")}


def scenario_tables(s: Scenario) -> dict[str, Any]:
    """The TOML tables of a scenario, as `scenario_from_dict` reads them. A part of the
    wrong type is refused here (ScenarioError naming its table); a value of the wrong kind
    is passed on as it is, for the reader to name."""
    for name, (kind, table) in (_PARTS | _OPTIONAL_PARTS).items():
        if getattr(s, name) is not None or name in _PARTS:
            _require(getattr(s, name), kind, table)
    for name, (kind, table) in _SEQUENCES.items():
        items = getattr(s, name)
        if not isinstance(items, tuple | list):
            raise ScenarioError(f"{table}: must be a tuple of {kind.__name__}, got "
                                f"{type(items).__name__}")
        for k, item in enumerate(items):
            _require(item, kind, f"{table}[{k}]")
    for k, d in enumerate(s.faults.dropouts):
        _require(d, Dropout, f"faults.dropouts[{k}]")
    for k, g in enumerate(() if s.wind is None else s.wind.gusts):
        _require(g, Gust, f"wind.gusts[{k}]")
    dims = len(s.bounds) if isinstance(s.bounds, tuple | list) else 2
    lim = s.limits
    limits: dict[str, Any] = {"tau": lim.tau, "speed_levels": lim.speed_levels,
                              "d_uav": lim.d_uav, "d_obs": lim.d_obs}
    if lim.max_vertical_speed is not None:
        limits["max_vertical_speed"] = lim.max_vertical_speed
    swarm: dict[str, Any] = {"assignment": str(s.assignment)}
    if s.show is None or s.show.takeoff is None:
        swarm["start"] = _formation_table(s.start, dims)
    if s.waypoints:
        swarm["waypoints"] = [{**_formation_table(w.formation, dims), "hold": w.hold,
                               **_light_table(w.colors)} for w in s.waypoints]
    else:
        swarm["target"] = _formation_table(s.target, dims)
    if s.classes:
        swarm["classes"] = [_class_table(c) for c in s.classes]
    tables: dict[str, Any] = {
        "name": s.name, "description": s.description, "workspace": {"bounds": s.bounds},
        "swarm": swarm, "limits": limits, "plant": _plant_table(s.plant),
        "run": {"max_steps": s.run.max_steps, "arrival_tolerance": s.run.arrival_tolerance,
                "collision_distance": s.run.collision_distance, "offline": s.run.offline},
        "planner": _planner_table(s.planner), "faults": _faults_table(s.faults),
        "obstacles": [_obstacle_table(o) for o in s.obstacles],
    }
    if lim.dynamics is not None:
        dyn = lim.dynamics
        tables["dynamics"] = {"max_acceleration": getattr(dyn, "max_acceleration", dyn)}
        if getattr(dyn, "max_turn_rate", None) is not None:
            tables["dynamics"]["max_turn_rate"] = dyn.max_turn_rate
        if getattr(dyn, "max_vertical_acceleration", None) is not None:
            tables["dynamics"]["max_vertical_acceleration"] = dyn.max_vertical_acceleration
    if s.random_obstacles is not None:
        r = s.random_obstacles
        tables["random_obstacles"] = {"count": r.count, "radius": r.radius,
                                      "placement": r.placement}
    if s.wind is not None:
        tables["wind"] = _wind_table(s.wind)
    if s.show is not None:
        tables["show"] = _show_table(s.show)
    if s.comms is not None:
        tables["comms"] = s.comms.table()
    return _plain(tables)


def _show_table(show: ShowSettings) -> dict[str, Any]:
    table: dict[str, Any] = {key: getattr(show, key) for key in (
        "min_distance", "max_horizontal_speed", "max_vertical_speed", "max_acceleration",
        "start_time")}
    if show.altitude is not None:
        table["altitude"] = show.altitude
    grid = ("rows", "cols", "spacing", "center", "rotation")
    if show.takeoff is not None:
        _require(show.takeoff, Takeoff, "show.takeoff")
        table["takeoff"] = {k: getattr(show.takeoff, k) for k in (*grid, "altitude")}
    if show.landing is not None:
        _require(show.landing, Landing, "show.landing")
        table["landing"] = "homes" if show.landing.homes else {
            k: getattr(show.landing, k) for k in grid}
    return table


def _require(value: Any, kind: type, name: str) -> None:
    if not isinstance(value, kind):
        raise ScenarioError(f"{name}: must be an eospp {kind.__name__}, got "
                            f"{type(value).__name__}")


def _plain(value: Any) -> Any:
    """TOML's values: tuples and arrays as lists, numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _formation_table(f: Formation, dims: int) -> dict[str, Any]:
    if not isinstance(f, Formation):
        raise ScenarioError(f"formation: must be an eospp Formation, got {type(f).__name__}")
    if f.kind == "points":
        return {"kind": f.kind, "points": f.points}
    keys = _FORMATION_KEYS.get(f.kind, ())
    if dims == 3:
        keys = (*keys, *_FORMATION_KEYS_3D.get(f.kind, ()))
    table = {"kind": f.kind}
    table.update({k: getattr(f, k) for k in keys if getattr(f, k) is not None})
    return table


def _class_table(c: UAVClass) -> dict[str, Any]:
    table = {"count": c.count, "radius": c.radius, "speed_levels": c.speed_levels}
    if c.max_vertical_speed is not None:
        table["max_vertical_speed"] = c.max_vertical_speed
    return table


def _plant_table(p: PlantSettings) -> dict[str, Any]:
    table = {"kind": str(p.kind), "altitude": p.altitude}
    for key in ("separation_margin", "clearance_margin", "max_acceleration"):
        if getattr(p, key) is not None:
            table[key] = getattr(p, key)
    return table


def _planner_table(p: PlannerSettings) -> dict[str, Any]:
    es = p.es
    table = {"mu": es.mu, "lambda": es.lam, "tournament_size": es.tournament_size,
             "crossover_rate": es.crossover_rate, "mutation_rate": es.mutation_rate,
             "arithmetic_weight": es.arithmetic_weight, "sigma0": es.sigma0, "zeta0": es.zeta0,
             "collision_check": str(p.collision_check), "penalty_weight": p.penalty_weight,
             "delta": p.delta, "fallback": p.fallback,
             "disturbance_observer": p.disturbance_observer, "preset": str(p.preset),
             "horizon": p.horizon}
    b = p.budget
    if b is not None:
        for key, value in (("budget_ms", None if b.seconds is None else b.seconds * 1000.0),
                           ("generations", b.generations), ("evaluations", b.evaluations)):
            if value is not None:
                table[key] = value
    return table


def _faults_table(f: Faults) -> dict[str, Any]:
    table: dict[str, Any] = {"position_noise": f.position_noise,
                             "dropouts": [{"uav": d.uav, "step": d.step} for d in f.dropouts]}
    if f.sensing_range is not None:
        table["sensing_range"] = f.sensing_range
    return table


def _obstacle_table(o: Obstacle) -> dict[str, Any]:
    if o.kind == ObstacleKind.CYLINDER:
        table = {"kind": str(o.kind), "center": o.center, "radius": o.radius, "z": o.z}
        if any(o.velocity):
            table["velocity"] = o.velocity  # for the reader to refuse: a cylinder is static
        return table
    table = {"kind": str(o.kind), "center": o.center, "radius": o.radius,
             "velocity": o.velocity}
    if o.z is not None:
        table["z"] = o.z
    return table


def _wind_table(w: Wind) -> dict[str, Any]:
    table: dict[str, Any] = {"velocity": w.velocity,
                             "gusts": [{"step": g.step, "velocity": g.velocity}
                                       for g in w.gusts]}
    if w.onset_range is not None:
        table["onset_range"] = w.onset_range
    elif w.onset_step is not None:
        table["onset_step"] = w.onset_step
    return table


def parse_scenario(text: str, default_name: str = "scenario", source: str = "<string>"
                   ) -> Scenario:
    """Parse scenario TOML text; raises `ScenarioError`."""
    try:
        data = tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML ({exc})") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ScenarioError(f"{source}: arrays or inline tables nested too deeply") from None
    return scenario_from_dict(data, default_name=default_name)
