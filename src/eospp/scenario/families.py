"""Procedurally generated scenario families: scenarios no planner was tuned on.

A family is a rule that draws one scenario from a random generator: walls with offset
openings (an S-shaped corridor, a zig-zag, a maze), counterflow through doors, antipodal
rings (2D) and spheres (3D), forests over a density sweep, funnels, crowds of moving
obstacles, walls to go over in 3D, mixed swarms through a gap. `generate(family, count,
seed)` gives `count` scenarios, instance k drawn from child k of `SeedSequence(seed)`, so
the same (family, seed) gives the same files on every machine; `with_dynamics` and
`with_wind` add acceleration limits or a constant wind to any of them. Instances are made
one at a time, so a caller writes each before the next is drawn. Each instance is
the data of a scenario file (`to_toml` writes it) and is validated by the reader's rules
(`scenario_from_dict`); a draw that breaks one of them (a start point in an obstacle's
clearance, say) is drawn again from the same stream.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from eospp import portable
from eospp.scenario.errors import ScenarioError
from eospp.scenario.model import Scenario
from eospp.scenario.reader import scenario_from_dict

SIDE = 60.0  # m, the side of the square workspace of the 2D families
SPACING = 2.5  # m, the spacing of generated formations (d_uav = 1.5 m)
WALL_RADIUS = 1.0  # m, the discs a wall is made of, touching
MAX_DRAWS = 50  # draws of one instance before the family is reported as broken
MAX_COUNT = 10_000  # instances one call makes (as a sweep's --runs)
CROWD_JITTER = 3.0  # s, how far a crowd disc's crossing may miss the swarm's passage
TOP_SPEED = 2.0  # m/s
LIMITS = {"tau": 0.2, "speed_levels": [0.0, 0.75, 1.5, TOP_SPEED], "d_uav": 1.5, "d_obs": 1.0}

Data = dict[str, Any]


def _cos(x: float) -> float:
    return float(portable.cos(x))  # the same on every CPU: the files do not depend on it


def _sin(x: float) -> float:
    return float(portable.sin(x))


@dataclass(frozen=True)
class Family:
    """A rule drawing one scenario's data from a generator."""

    name: str
    description: str
    draw: Callable[[np.random.Generator, int], Data]  # (rng, instance index) -> data


def _grid(rows: int, cols: int, center: tuple[float, ...], spacing: float = SPACING,
          layers: int | None = None) -> Data:
    g: Data = {"kind": "grid", "rows": rows, "cols": cols, "spacing": spacing,
               "center": [round(c, 3) for c in center]}
    if layers is not None:
        g["layers"] = layers
    return g


def _base(name: str, description: str, start: Data, target: Data, max_steps: int,
          bounds: list[list[float]] | None = None) -> Data:
    return {"name": name, "description": description,
            "workspace": {"bounds": bounds or [[0.0, SIDE], [0.0, SIDE]]},
            "swarm": {"start": start, "target": target}, "limits": dict(LIMITS),
            "run": {"max_steps": max_steps, "arrival_tolerance": 0.25,
                    "collision_distance": 0.5},
            "obstacles": []}


def _wall(y: float, openings: list[tuple[float, float]], x_range: tuple[float, float] = (0.0,
          SIDE), r: float = WALL_RADIUS) -> list[Data]:
    """Touching discs of radius r along y = const from x_range[0] to x_range[1], leaving
    each opening (centre x, width between disc boundaries) free."""
    discs = []
    x = x_range[0] + r
    while x <= x_range[1] - r + 1e-9:
        free = any(abs(x - c) < w / 2 + r for c, w in openings)
        if not free:
            discs.append({"center": [round(x, 3), round(y, 3)], "radius": r})
        x += 2 * r
    return discs


def _walls_with_openings(rng: np.random.Generator, walls: int, alternate: bool,
                         width: tuple[float, float]) -> list[Data]:
    ys = np.linspace(18.0, 42.0, walls) if walls > 1 else np.array([30.0])
    out = []
    side = rng.integers(0, 2)
    for k, y in enumerate(ys):
        w = float(rng.uniform(*width))
        if alternate:  # openings near alternate walls of the workspace
            left = (k + side) % 2 == 0
            c = float(rng.uniform(8.0, 16.0)) if left else float(rng.uniform(44.0, 52.0))
        else:
            c = float(rng.uniform(8.0, 52.0))
        out += _wall(float(y), [(c, w)])
    return out


def _s_corridor(rng: np.random.Generator, k: int) -> Data:
    d = _base(f"s-corridor-{k}", "Two walls across the workspace, each with one opening, "
              "near opposite sides: the way is S-shaped.",
              _grid(3, 3, (30.0, 7.0)), _grid(3, 3, (30.0, 53.0)), 900)
    d["obstacles"] = _walls_with_openings(rng, 2, True, (6.0, 8.0))
    return d


def _zigzag(rng: np.random.Generator, k: int) -> Data:
    walls = int(rng.integers(3, 5))
    d = _base(f"zigzag-{k}", f"{walls} walls across the workspace with openings near "
              "alternate sides: a zig-zag corridor.",
              _grid(3, 3, (30.0, 6.0)), _grid(3, 3, (30.0, 54.0)), 1200)
    d["obstacles"] = _walls_with_openings(rng, walls, True, (6.0, 8.0))
    return d


def _maze(rng: np.random.Generator, k: int) -> Data:
    walls = int(rng.integers(2, 4))
    d = _base(f"maze-{k}", f"{walls} walls with one or two openings anywhere, and loose "
              "discs between them.", _grid(3, 3, (30.0, 6.0)), _grid(3, 3, (30.0, 54.0)),
              1200)
    ys = np.linspace(18.0, 42.0, walls)
    obstacles: list[Data] = []
    for y in ys:
        n_open = int(rng.integers(1, 3))
        centres = np.sort(rng.uniform(8.0, 52.0, n_open))
        if n_open == 2 and centres[1] - centres[0] < 12.0:
            centres = centres[:1]
        obstacles += _wall(float(y), [(float(c), float(rng.uniform(6.0, 8.0)))
                                      for c in centres])
    for y0, y1 in itertools.pairwise(ys):
        for _ in range(int(rng.integers(0, 3))):
            obstacles.append({"center": [round(float(rng.uniform(10, 50)), 3),
                                         round(float((y0 + y1) / 2), 3)],
                              "radius": round(float(rng.uniform(1.0, 2.0)), 3)})
    d["obstacles"] = obstacles
    return d


def _counterflow(rng: np.random.Generator, k: int) -> Data:
    doors = int(rng.integers(1, 4))
    cols = int(rng.integers(3, 5))
    a, b = _grid(2, cols, (30.0, 10.0)), _grid(2, cols, (30.0, 50.0))
    pa = _points(a)
    pb = _points(b)
    d = _base(f"counterflow-{k}", f"Two groups of {2 * cols} swap sides through a wall with "
              f"{doors} door{'s' if doors > 1 else ''} (fixed assignment: each group must "
              "cross the other).",
              {"kind": "points", "points": pa + pb}, {"kind": "points", "points": pb + pa},
              1200)
    d["swarm"]["assignment"] = "fixed"
    centres = np.linspace(SIDE / (doors + 1), SIDE - SIDE / (doors + 1), doors)
    d["obstacles"] = _wall(30.0, [(float(c + rng.uniform(-3, 3)), float(rng.uniform(6.0, 8.0)))
                                  for c in centres])
    return d


def _points(grid: Data) -> list[list[float]]:
    rows, cols, s = grid["rows"], grid["cols"], grid["spacing"]
    cx, cy = grid["center"]
    return [[round(cx + (j - (cols - 1) / 2) * s, 3), round(cy + (i - (rows - 1) / 2) * s, 3)]
            for i in range(rows) for j in range(cols)]


def _antipodal_ring(rng: np.random.Generator, k: int) -> Data:
    n = int(rng.integers(8, 33))
    radius = max(20.0, n * 2.2 / (2 * math.pi) + 2.0)
    phase = float(rng.uniform(0, 2 * math.pi))
    angles = phase + 2 * math.pi * np.arange(n) / n
    pts = [[round(30 + radius * _cos(a), 3), round(30 + radius * _sin(a), 3)]
           for a in angles]
    d = _base(f"antipodal-ring-{k}", f"{n} UAVs on a circle of radius {radius:.1f} m, each to "
              "the opposite point (fixed assignment): all meet in the middle.",
              {"kind": "points", "points": pts},
              {"kind": "points", "points": pts[n // 2:] + pts[:n // 2]}, 1000)
    d["swarm"]["assignment"] = "fixed"
    return d


def _antipodal_sphere(rng: np.random.Generator, k: int) -> Data:
    n = int(rng.integers(12, 41))
    radius = max(12.0, math.sqrt(n) * 1.6)
    golden = math.pi * (3 - math.sqrt(5))
    twist = float(rng.uniform(0, 2 * math.pi))
    pts = []
    for i in range(n):
        z = 1 - (2 * i + 1) / n
        r, a = math.sqrt(1 - z * z), twist + golden * i
        pts.append([round(30 + radius * r * _cos(a), 3),
                    round(30 + radius * r * _sin(a), 3), round(25 + radius * z, 3)])
    opposite = [[round(60 - p[0], 3), round(60 - p[1], 3), round(50 - p[2], 3)] for p in pts]
    d = _base(f"antipodal-sphere-{k}", f"3D: {n} UAVs on a sphere of radius {radius:.1f} m, "
              "each to the opposite point (fixed assignment).",
              {"kind": "points", "points": pts}, {"kind": "points", "points": opposite},
              1000, bounds=[[0.0, SIDE], [0.0, SIDE], [0.0, 50.0]])
    d["swarm"]["assignment"] = "fixed"
    d["limits"]["max_vertical_speed"] = 1.0
    return d


def _forest(rng: np.random.Generator, k: int) -> Data:
    density = 0.04 + 0.02 * (k % 5)  # obstacle area per workspace area, swept over instances
    d = _base(f"forest-{k}", f"Random discs (r 0.8-2 m) covering {100 * density:.0f} % of the "
              "field between the formations.", _grid(3, 4, (30.0, 6.0)),
              _grid(3, 4, (30.0, 54.0)), 900)
    area, obstacles = 0.0, []
    while area < density * SIDE * 34.0:
        r = float(rng.uniform(0.8, 2.0))
        obstacles.append({"center": [round(float(rng.uniform(2, 58)), 3),
                                     round(float(rng.uniform(13, 47)), 3)],
                          "radius": round(r, 3)})
        area += math.pi * r * r
    d["obstacles"] = obstacles
    return d


def _funnel(rng: np.random.Generator, k: int) -> Data:
    exit_width = float(rng.uniform(5.0, 8.0))
    d = _base(f"funnel-{k}", f"Two walls converge to an exit {exit_width:.1f} m wide.",
              _grid(3, 5, (30.0, 8.0)), _grid(3, 5, (30.0, 52.0)), 1000)
    obstacles = []
    for sign in (-1.0, 1.0):
        x0, y0 = 30.0 + sign * 28.0, 18.0
        x1, y1 = 30.0 + sign * (exit_width / 2 + WALL_RADIUS), 34.0
        steps = int(math.hypot(x1 - x0, y1 - y0) / (2 * WALL_RADIUS)) + 1
        for t in np.linspace(0, 1, steps):
            obstacles.append({"center": [round(x0 + t * (x1 - x0), 3),
                                         round(y0 + t * (y1 - y0), 3)],
                              "radius": WALL_RADIUS})
    d["obstacles"] = obstacles
    return d


def _crowd(rng: np.random.Generator, k: int) -> Data:
    """Moving discs that cross the swarm's way as it passes: disc i crosses at height y_i
    and is timed to reach the swarm's column (x = 30) within CROWD_JITTER s of when the
    swarm, flying straight at top speed, reaches y_i. (Started 20 m off the workspace's
    sides with no timing, the discs never came within 9 m of the swarm: a free
    translation.)"""
    n = int(rng.integers(4, 9))
    d = _base(f"crowd-{k}", f"{n} moving discs cross the swarm's way from the sides, as it "
              "passes.", _grid(3, 3, (30.0, 8.0)), _grid(3, 3, (30.0, 52.0)), 900)
    obstacles = []
    for i in range(n):
        side = -1.0 if i % 2 == 0 else 1.0  # -1: from the left, moving right
        speed = float(rng.uniform(0.5, 1.5))
        y = float(rng.uniform(18, 42))
        meet = (y - 8.0) / TOP_SPEED + float(rng.uniform(-CROWD_JITTER, CROWD_JITTER))  # s
        obstacles.append({"center": [round(30.0 + side * speed * max(meet, 0.0), 3),
                                     round(y, 3)],
                          "radius": round(float(rng.uniform(1.0, 2.0)), 3),
                          "velocity": [round(-side * speed, 3), 0.0]})
    d["obstacles"] = obstacles
    return d


def _wall_over(rng: np.random.Generator, k: int) -> Data:
    height = float(rng.uniform(12.0, 22.0))
    d = _base(f"wall-over-{k}", f"3D: a wall of buildings across the whole width, "
              f"{height:.0f} m high under a 35 m ceiling: the way is over it.",
              _grid(3, 3, (30.0, 8.0, 6.0), layers=2), _grid(3, 3, (30.0, 52.0, 6.0),
                                                              layers=2), 1200,
              bounds=[[0.0, SIDE], [0.0, SIDE], [0.0, 35.0]])
    d["limits"]["max_vertical_speed"] = 1.0
    r = 3.0
    d["obstacles"] = [{"kind": "cylinder", "center": [round(x, 3), 30.0], "radius": r,
                       "z": [0.0, round(height, 3)]}
                      for x in np.arange(r, SIDE, 2 * r * 0.95)]
    return d


def _mixed_gap(rng: np.random.Generator, k: int) -> Data:
    width = float(rng.uniform(7.0, 10.0))
    d = _base(f"mixed-gap-{k}", f"A mixed swarm (6 small fast, 6 large slow UAVs) through a "
              f"gap {width:.1f} m wide.", _grid(3, 4, (30.0, 10.0)),
              _grid(3, 4, (30.0, 50.0), spacing=3.0), 1000)
    d["swarm"]["classes"] = [
        {"count": 6, "radius": 0.5, "speed_levels": [0.0, 1.0, 2.0, 3.0]},
        {"count": 6, "radius": 1.0, "speed_levels": [0.0, 0.5, 1.0, 1.5]}]
    d["obstacles"] = _wall(30.0, [(float(rng.uniform(20, 40)), width)])
    return d


FAMILIES: dict[str, Family] = {f.name: f for f in (
    Family("s-corridor", "two walls, openings near opposite sides (an S-shaped way)",
           _s_corridor),
    Family("zigzag", "3-4 walls, openings near alternate sides", _zigzag),
    Family("maze", "2-3 walls with 1-2 openings anywhere, loose discs between", _maze),
    Family("counterflow", "two groups swap sides through 1-3 doors (fixed assignment)",
           _counterflow),
    Family("antipodal-ring", "8-32 UAVs on a circle, each to the opposite point",
           _antipodal_ring),
    Family("antipodal-sphere", "3D: 12-40 UAVs on a sphere, each to the opposite point",
           _antipodal_sphere),
    Family("forest", "random discs, 4-12 % of the field (a sweep over instances)", _forest),
    Family("funnel", "two converging walls to a narrow exit", _funnel),
    Family("crowd", "4-8 moving discs cross the swarm's way", _crowd),
    Family("wall-over", "3D: a wall of buildings across the width, to fly over",
           _wall_over),
    Family("mixed-gap", "a mixed swarm through one gap in a wall", _mixed_gap),
)}


def with_dynamics(data: Data, rng: np.random.Generator) -> Data:
    """The scenario with acceleration limits of 1-2 m/s² (a double integrator)."""
    out = {**data, "dynamics": {"max_acceleration": round(float(rng.uniform(1.0, 2.0)), 3)}}
    out["name"] += "-dynamics"
    return out


def with_wind(data: Data, rng: np.random.Generator) -> Data:
    """The scenario with a constant unobserved wind of 0.2-0.5 m/s from step 5 on."""
    speed, angle = float(rng.uniform(0.2, 0.5)), float(rng.uniform(0, 2 * math.pi))
    dims = len(data["workspace"]["bounds"])
    velocity = [round(speed * _cos(angle), 3), round(speed * _sin(angle), 3)]
    out = {**data, "wind": {"velocity": velocity + [0.0] * (dims - 2), "onset_step": 5}}
    out["name"] += "-wind"
    return out


def generate(family: str, count: int, seed: int = 0, *, dynamics: bool = False,
             wind: bool = False) -> Iterator[tuple[Data, Scenario]]:
    """`count` instances of `family`, one at a time: (file data, validated scenario) each,
    instance k from `SeedSequence(seed, spawn_key=(k,))` (child k of SeedSequence(seed)).
    ValueError for an unknown family or a count outside [1, MAX_COUNT]."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r} (choose from {', '.join(FAMILIES)})")
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_COUNT:
        raise ValueError(f"count: must be an integer from 1 to {MAX_COUNT}, got {count!r}")
    return (_instance(family, k, seed, dynamics, wind) for k in range(count))


def _instance(family: str, k: int, seed: int, dynamics: bool, wind: bool
              ) -> tuple[Data, Scenario]:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))
    for _ in range(MAX_DRAWS):
        data = FAMILIES[family].draw(rng, k)
        if dynamics:
            data = with_dynamics(data, rng)
        if wind:
            data = with_wind(data, rng)
        try:
            return data, scenario_from_dict(_without_empty(data))
        except ScenarioError:
            continue
    raise RuntimeError(f"family {family!r}: no valid instance {k} in {MAX_DRAWS} draws")


def _without_empty(data: Data) -> Data:
    return {k: v for k, v in data.items() if v != []}


def to_toml(data: Data) -> str:
    """A scenario's data as the text of a scenario file (tables, inline tables for the
    formations, arrays of tables for obstacles and classes)."""
    data = _without_empty(data)
    lines = [f"{key} = {_value(value)}" for key, value in data.items()
             if not isinstance(value, dict | list) or _is_array(value)]
    for key, value in data.items():
        if isinstance(value, dict):
            lines += ["", f"[{key}]"]
            for k, v in value.items():
                if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                    continue
                lines.append(f"{k} = {_value(v)}")
            for k, v in value.items():
                if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                    for item in v:
                        lines += ["", f"[[{key}.{k}]]"] + [f"{a} = {_value(b)}"
                                                           for a, b in item.items()]
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            for item in value:
                lines += ["", f"[[{key}]]"] + [f"{a} = {_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def _is_array(value: Any) -> bool:
    return isinstance(value, list) and not (value and all(isinstance(x, dict) for x in value))


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")
