"""Reading scenario files (docs/model.md, Interfaces): TOML to a validated `Scenario`.

Every key has the paper's value as its default and unknown keys are rejected. A bad file is
rejected with one `ScenarioError` naming the field and the problem. One parse function per
table is here; reading one table's values is `scenario.table`, the cross-field rules are
`scenario.rules`, and the way back (a Scenario as tables) is `scenario.writer`.

A workspace with three rows makes the scenario 3D: every point, velocity and
wind is then [x, y, z], and the tables that differ take the dimension `dims` from the
workspace, which is read first.
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from eospp.comms.model import Comms
from eospp.observation import Limits
from eospp.optimizers.es import ESConfig
from eospp.planners.keys import apply, budget_of, planner_keys
from eospp.planners.settings import PlannerSettings, survival_error
from eospp.problem.assignment import AssignmentRule
from eospp.problem.dynamics import Dynamics
from eospp.scenario.errors import ScenarioError
from eospp.scenario.formations import FORMATION_KEYS, FORMATION_KEYS_3D, Formation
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
from eospp.scenario.rules import MAX_UAVS, check_geometry, estimated_memory_mb
from eospp.scenario.table import (
    MAX_COUNT,
    T,
    Table,
    kind_of,
    read_color,
    read_number,
    read_point,
    read_vector,
)
from eospp.scenario.writer import scenario_tables

NEEDS_3D = "only in a 3D workspace (three rows in workspace.bounds)"


def _formation(t: Table, *, needs_count: bool, dims: int = 2) -> Formation:
    """A formation table; `needs_count`: a line, circle or sphere must say how many points
    (a start formation; a target formation follows the swarm size). In 3D (`dims` = 3)
    every point and the centre are [x, y, z], and the centre is required."""
    kind = t.string("kind", choices=tuple(FORMATION_KEYS))
    if kind == "sphere" and dims != 3:
        raise ScenarioError(f"{t._field('kind')}: 'sphere' is {NEEDS_3D}")
    allowed = set(FORMATION_KEYS[kind]) | {"kind"}
    extra = set(FORMATION_KEYS_3D.get(kind, ()))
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
        pts = tuple(read_point(p, f"{t._field('points')}[{i}]", dims) for i, p in enumerate(raw))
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


def _planner(t: Table) -> PlannerSettings:
    """The `[planner]` table, each key read and checked by its declaration
    (`eospp.planners.keys`): one line naming the key and its range when it is out of it."""
    keys = planner_keys()
    values: dict[str, Any] = {}
    for key, declared in keys.items():
        if t.has(key):
            try:
                values[key] = declared.convert(t.raw(key))
            except ValueError as exc:
                raise ScenarioError(f"{t._field(key)}: {exc}") from None
    es = replace(ESConfig(), **{keys[k].field: v for k, v in values.items()
                                if keys[k].owner == "ESConfig"})
    problem = survival_error(es)
    if problem is not None:
        raise ScenarioError(f"{t._field('lambda')}: {problem}")
    if values.get("evaluations", es.mu) < es.mu:
        raise ScenarioError(f"{t._field('evaluations')}: must be >= mu ({es.mu}), got "
                            f"{values['evaluations']}")
    return apply(PlannerSettings(budget=budget_of(values, None)), values)


def _boolean(t: Table, key: str, default: bool) -> bool:
    if not t.has(key):
        return default
    value = t.raw(key)
    if not isinstance(value, bool):
        raise ScenarioError(f"{t._field(key)}: must be true or false, got {kind_of(value)}")
    return value


def _wind(t: Table, dims: int = 2) -> Wind:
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


def _comms(t: Table) -> Comms:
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


def _faults(t: Table) -> Faults:
    dropouts = _each(t.tables("dropouts"), lambda d: Dropout(
        uav=d.integer("uav", minimum=0, required=True),
        step=d.integer("step", minimum=0, required=True)))
    sensing = t.number("sensing_range", positive=True) if t.has("sensing_range") else None
    return Faults(position_noise=t.number("position_noise", 0.0, nonneg=True),
                  sensing_range=sensing, dropouts=dropouts)


def _workspace(t: Table) -> tuple[tuple[float, float], ...]:
    """[[xmin, xmax], [ymin, ymax]], or with a third row [zmin, zmax]: a 3D workspace."""
    if not t.has("bounds"):
        return Scenario.bounds
    raw = t.raw("bounds")
    if not isinstance(raw, list) or len(raw) not in (2, 3):
        raise ScenarioError("workspace.bounds: must be [[xmin, xmax], [ymin, ymax]], or with "
                            "a third row [zmin, zmax] for 3D")
    rows = tuple(read_vector(row, f"workspace.bounds[{axis}]") for axis, row in enumerate(raw))
    for axis, (lo, hi) in enumerate(rows):
        if hi <= lo:
            raise ScenarioError(f"workspace.bounds[{axis}]: max must be > min, "
                                f"got [{lo:g}, {hi:g}]")
    return rows


def _swarm(t: Table, dims: int = 2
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


def _waypoint(t: Table, dims: int = 2) -> Waypoint:
    """One `[[swarm.waypoints]]` table: a formation table as for `target`, plus `hold` (s)
    and its light, `color = "#rrggbb"` or `colors = ["#rrggbb", ...]` (one a point)."""
    hold = t.number("hold", 0.0, nonneg=True)
    if t.has("color") and t.has("colors"):
        raise ScenarioError(f"{t.path}: give color or colors, not both")
    if t.has("color"):
        colors: tuple[str, ...] = (read_color(t.raw("color"), f"{t.path}.color"),)
    elif t.has("colors"):
        value = t.raw("colors")
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"{t.path}.colors: must be a non-empty array of \"#rrggbb\" "
                                f"strings, got {kind_of(value)}")
        colors = tuple(read_color(c, f"{t.path}.colors[{i}]") for i, c in enumerate(value))
    else:
        colors = ()
    light = ("hold", "color", "colors")
    rest = Table({k: v for k, v in t.data.items() if k not in light}, t.path)
    formation = _formation(rest, needs_count=False, dims=dims)
    t.used |= rest.used
    return Waypoint(formation=formation, hold=hold, colors=colors)


def _dynamics(t: Table, dims: int) -> Dynamics:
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


def _plant(t: Table) -> PlantSettings:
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


def _show(t: Table, dims: int) -> ShowSettings:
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


def _ground_grid(t: Table) -> dict[str, Any]:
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


def _takeoff(t: Table) -> Takeoff:
    grid = _ground_grid(t)
    return Takeoff(**grid, altitude=t.number("altitude", Takeoff.altitude, positive=True))


def _landing(t: Table) -> Landing:
    return Landing(homes=False, **_ground_grid(t))


def _uav_class(t: Table, dims: int) -> UAVClass:
    """One `[[swarm.classes]]` table: count, radius, speed_levels, max_vertical_speed (3D)."""
    count = t.integer("count", minimum=1, required=True)
    radius = t.number("radius", positive=True, required=True)
    if not t.has("speed_levels"):
        raise ScenarioError(f"{t._field('speed_levels')}: missing")
    levels = _speed_levels(t.raw("speed_levels"), t._field("speed_levels"))
    return UAVClass(count=count, radius=radius, speed_levels=levels,
                    max_vertical_speed=_vertical_speed(t, dims))


def _vertical_speed(t: Table, dims: int) -> float | None:
    if not t.has("max_vertical_speed"):
        return None
    if dims != 3:
        raise ScenarioError(f"{t._field('max_vertical_speed')}: {NEEDS_3D}")
    return t.number("max_vertical_speed", positive=True)


def _speed_levels(raw: Any, name: str) -> tuple[float, ...]:
    """Speed levels, m/s: at least two, the first 0 (hover), strictly increasing."""
    if not isinstance(raw, list) or len(raw) < 2:
        raise ScenarioError(f"{name}: must be an array of at least 2 speeds")
    levels = tuple(read_number(v, f"{name}[{i}]", nonneg=True) for i, v in enumerate(raw))
    if any(b <= a for a, b in itertools.pairwise(levels)):
        raise ScenarioError(f"{name}: must be strictly increasing")
    if levels[0] != 0.0:
        raise ScenarioError(f"{name}: the first level must be 0 (hover), got {levels[0]:g}")
    return levels


def _limits(t: Table, dims: int = 2) -> Limits:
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


def _obstacle(t: Table, dims: int = 2) -> Obstacle:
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
    bottom, top = read_vector(t.raw("z"), t._field("z"))
    if top <= bottom:
        raise ScenarioError(f"{t._field('z')}: top must be > bottom, got [{bottom:g}, {top:g}]")
    return Obstacle(center=center, radius=radius, velocity=(0.0, 0.0, 0.0), kind=kind,
                    z=(bottom, top))


def _random_obstacles(t: Table, dims: int = 2) -> RandomObstacles:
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


def _run(t: Table) -> RunSettings:
    d = RunSettings()
    return RunSettings(
        max_steps=t.integer("max_steps", d.max_steps, minimum=1),
        arrival_tolerance=t.number("arrival_tolerance", d.arrival_tolerance, positive=True),
        collision_distance=t.number("collision_distance", d.collision_distance,
                                    positive=True),
        offline=_boolean(t, "offline", d.offline),
    )


def _each(tables: list[Table], parse: Callable[[Table], T]) -> tuple[T, ...]:
    """Every table of an array of tables read by `parse`, unknown keys rejected."""
    out = []
    for t in tables:
        out.append(parse(t))
        t.finish()
    return tuple(out)


def scenario_from_dict(data: dict[str, Any], default_name: str = "scenario") -> Scenario:
    """Build and validate a scenario from parsed TOML; raises `ScenarioError`."""
    top = Table(data, "")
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
    check_geometry(scenario)
    return scenario


def check_scenario(scenario: Scenario) -> None:
    """Hold a `Scenario` built or changed in code (`dataclasses.replace`) to the rules of a
    file: its tables (`scenario_tables`) are read back by `scenario_from_dict`, so every
    check has one home, the reader's. Raises `ScenarioError` (a ValueError) naming the
    field as a file's would (`run.collision_distance`, `swarm.classes`, `wind.velocity`)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: must be an eospp Scenario, got "
                            f"{type(scenario).__name__}")
    scenario_from_dict(scenario_tables(scenario), default_name="scenario")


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


__all__ = ["MAX_UAVS", "check_scenario", "estimated_memory_mb", "parse_scenario",
           "scenario_from_dict", "scenario_tables"]
