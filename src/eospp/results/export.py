"""Flown trajectories for drone-show tools, and a show safety report.

Files written into a run's output folder DIR:

- ``DIR/csv/drone_000.csv``, one file per UAV: header ``t,x,y,z,red,green,blue``, one row per
  planning step, t = start_time + step·τ in s (`[show] start_time`, 0 by default), positions
  in m, the light's colour 0-255 each.
- ``DIR/show.skyc``: a Skybrush compiled show, a ZIP holding ``show.json`` (structure below),
  with each drone's light programme.
- ``DIR/skybrush.zip``: Skybrush Studio's zipped CSV (`eospp.results.skybrush`).
- ``DIR/crazyflie/``: Crazyflie piecewise-polynomial trajectories (`eospp.results.crazyflie`).
- ``DIR/safety.json`` and ``DIR/safety.md``: minimum distance over the flown straight
  segments, horizontal and vertical speed and acceleration against settable limits, with
  the time and UAVs of each extreme, and what the simulator recorded (a collision or a
  safety violation fails the show whatever the limits).

A 2-D run (positions (T+1, N, 2)) flies at the constant height ``altitude``, the run's own
``[plant] altitude`` (10 m by default, a hover height); a 3-D run (T+1, N, 3) is exported
with its flown z, as it is. ``DIR/csv`` is a folder of its own (a symbolic link there is
refused), and holds exactly the run's drone files once the export is done.
Every UAV is exported over the whole run: one that dropped out hovers where it stopped, and
its constant positions are what it flies.

``show.json`` follows the documented Skybrush show specification (version 1): ``version``,
``settings.validation`` (minDistance, maxVelocityXY, maxVelocityZ), ``swarm.drones[]`` of
type ``generic`` whose ``settings`` hold ``name``, ``home``, ``trajectory`` =
``{version: 1, points: [[t, [x, y, z], []], ...]}`` and ``lights`` = ``{version: 1, data:
base64 of the light bytecode}`` (`eospp.results.lights.light_program`), where each point
ends a straight segment from the previous one (no Bézier control points),
``environment.type = "outdoor"`` and ``meta.title``. Consecutive steps of one
constant-velocity straight motion are merged into one segment; no segment is longer than
60 s (Skybrush compiles at most 65.5 s a segment).
"""

from __future__ import annotations

import base64
import io
import json
import math
import re
import zipfile
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import closest_approach
from eospp.results.crazyflie import CRAZYFLIE_FOLDER, write_crazyflie
from eospp.results.files import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    own_folder,
    save_figure,
)
from eospp.results.formats import CSV_FOLDER
from eospp.results.formats import EXPORT_FORMATS as EXPORT_FORMATS
from eospp.results.formats import parse_formats as parse_formats
from eospp.results.holds import hold_report, holds_markdown
from eospp.results.lights import (
    LightKeys,
    light_keys,
    light_program,
    play_light_program,
    sample_colors,
    white_keys,
)
from eospp.results.metrics import violations
from eospp.results.skybrush import SKYBRUSH_CSV_NAME, write_skybrush_csv
from eospp.results.text import markdown_text
from eospp.world.record import Outcome, RunResult

DEFAULT_ALTITUDE = 10.0  # m, height of a 2-D run in the exported show
CSV_HEADER = "t,x,y,z,red,green,blue"
SKYC_NAME = "show.skyc"
POSITION_DECIMALS = 4  # 0.1 mm: written coordinates are within 0.05 mm of the run
TIME_DECIMALS = 6  # s
STRAIGHT_EPS = 1e-9  # m, step displacements this close count as one constant velocity
MERGE_TOLERANCE = 1e-4  # m, a merged segment never strays further from the flown steps
MAX_SEGMENT_S = 60.0  # s, Skybrush accepts at most 65.5 s per trajectory segment
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed member date: the same run gives the same bytes


@dataclass(frozen=True)
class ShowLimits:
    """Safety limits of a drone show; the defaults are those of drone-show tools."""

    min_distance: float = 3.0  # m, between any two drones
    max_horizontal_speed: float = 10.0  # m/s, |v_xy|
    max_vertical_speed: float = 2.0  # m/s, |v_z|
    max_acceleration: float = 4.0  # m/s², |Δv| / τ

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ShowLimits.{name}: must be a positive finite number, "
                                 f"got {value!r}")


class ShowTrajectories(NamedTuple):
    """Trajectories read back from a show file: sample times, positions and colours."""

    t: np.ndarray  # (K,) float, s
    positions: np.ndarray  # (K, N, 3) float, m
    colors: np.ndarray  # (K, N, 3) int, 0-255


# --- shapes ---------------------------------------------------------------------------------

def show_positions(positions: np.ndarray, altitude: float = DEFAULT_ALTITUDE) -> np.ndarray:
    """The flown positions in 3-D: (T+1, N, 2) gets z = `altitude`, (T+1, N, 3) is kept.

    positions: (T+1, N, 2 or 3) float, m. Returns (T+1, N, 3) float, m.
    """
    p = np.asarray(positions, dtype=float)
    if p.ndim != 3 or p.shape[2] not in (2, 3) or p.shape[0] < 1:
        raise ValueError(f"positions: expected shape (T+1, N, 2) or (T+1, N, 3), "
                         f"got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions: must be finite")
    if p.shape[2] == 3:
        return p
    if not math.isfinite(altitude):
        raise ValueError(f"altitude: must be finite, got {altitude!r}")
    return np.concatenate([p, np.full((*p.shape[:2], 1), float(altitude))], axis=2)


def show_times(samples: int, tau: float, start_time: float = 0.0) -> np.ndarray:
    """Sample times t = start_time + step·τ, (samples,) float, s (start_time: the show
    time of the first sample, `[show] start_time`)."""
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"tau: must be a positive finite number, got {tau!r}")
    if not (math.isfinite(start_time) and start_time >= 0):
        raise ValueError(f"start_time: must be a finite number >= 0, got {start_time!r}")
    return float(start_time) + np.arange(samples) * float(tau)


def drone_name(uav: int) -> str:
    """Name of UAV `uav` (its index in the run) in the exported files: drone_000, ..."""
    return f"drone_{uav:03d}"


_DRONE_CSV = re.compile(r"drone_(\d{3,})\.csv")


def drone_files(directory: str | Path) -> dict[int, Path]:
    """The files of `directory` named as `write_csv` names them, by UAV index (drone_000.csv
    is 0; drone_0001.csv or drone_x.csv are not such names)."""
    found = {}
    for path in Path(directory).iterdir():
        match = _DRONE_CSV.fullmatch(path.name)
        if match and path.name == f"{drone_name(int(match[1]))}.csv" and not path.is_dir():
            found[int(match[1])] = path
    return dict(sorted(found.items()))


# --- CSV ------------------------------------------------------------------------------------

def _white(samples: int, n: int) -> np.ndarray:
    return np.full((samples, n, 3), 255, dtype=np.uint8)


def write_csv(positions: np.ndarray, tau: float, out_dir: str | Path, *,
              altitude: float = DEFAULT_ALTITUDE, colors: np.ndarray | None = None,
              start_time: float = 0.0) -> list[Path]:
    """One CSV file per UAV in `out_dir` (drone_000.csv, ...): ``t,x,y,z,red,green,blue``, a
    row per step.

    positions: (T+1, N, 2 or 3) float, m; tau: step length, s; colors: (T+1, N, 3) uint8,
    the light at each sample (`lights.sample_colors`; None: white); start_time: s, the show
    time of the first row. Returns the paths written.
    The drone files of an earlier, larger export there (drone_N.csv and beyond) are removed
    once every new file is in place; no other file is touched.
    """
    xyz = np.round(show_positions(positions, altitude), POSITION_DECIMALS)
    t = np.round(show_times(len(xyz), tau, start_time), TIME_DECIMALS)
    rgb = _white(*xyz.shape[:2]) if colors is None else colors
    row = f"%.{TIME_DECIMALS}f,%.{POSITION_DECIMALS}f,%.{POSITION_DECIMALS}f," \
          f"%.{POSITION_DECIMALS}f,%d,%d,%d"
    out = Path(out_dir)
    paths = []
    for uav in range(xyz.shape[1]):
        table = np.column_stack([t, xyz[:, uav, :], rgb[:, uav, :]])
        body = "\n".join(row % tuple(r) for r in table.tolist())
        path = out / f"{drone_name(uav)}.csv"
        atomic_write_text(path, f"{CSV_HEADER}\n{body}\n")
        paths.append(path)
    out.mkdir(parents=True, exist_ok=True)  # a run of no UAV writes none
    for uav, stale in drone_files(out).items():
        if uav >= xyz.shape[1]:
            stale.unlink(missing_ok=True)
    return paths


def read_csv_dir(directory: str | Path) -> ShowTrajectories:
    """Read back the drone files of `directory` (`drone_files`), in UAV order: drone_000 to
    drone_{N−1}, none missing; all share one time axis."""
    files = drone_files(directory)
    if not files:
        raise ValueError(f"{directory}: no drone_*.csv files")
    missing = sorted(set(range(len(files))) - set(files))
    if missing:
        raise ValueError(f"{directory}: {drone_name(missing[0])}.csv is missing "
                         f"({len(files)} drone files, up to {files[max(files)].name})")
    times, columns = None, []
    for path in files.values():
        with path.open(encoding="utf-8") as fh:
            header = fh.readline().strip().replace(" ", "")
            if header != CSV_HEADER:
                raise ValueError(f"{path}: header must be {CSV_HEADER!r}, got {header!r}")
            table = np.loadtxt(fh, delimiter=",", ndmin=2)
        if table.shape[1] != 7:
            raise ValueError(f"{path}: expected 7 columns, got {table.shape[1]}")
        if times is None:
            times = table[:, 0]
        elif len(table) != len(times) or not np.array_equal(table[:, 0], times):
            raise ValueError(f"{path}: times differ from {files[0].name}")
        columns.append(table[:, 1:])
    data = np.stack(columns, axis=1)
    assert times is not None  # at least one drone file, read above
    return ShowTrajectories(times, data[..., :3], data[..., 3:].astype(int))


# --- Skybrush .skyc -------------------------------------------------------------------------

def keypoint_steps(xyz: np.ndarray, tau: float) -> list[np.ndarray]:
    """Per UAV, the steps that end a straight constant-velocity segment (first and last kept).

    xyz: (T+1, N, 3) float, m. A step k is dropped when the displacements into and out of it
    agree within STRAIGHT_EPS; every step that is a multiple of MAX_SEGMENT_S / τ is kept.
    The chord through the kept steps is then checked against every flown step, and a UAV whose
    chord strays by more than MERGE_TOLERANCE keeps all its steps. Returns N int arrays.
    """
    samples, n = xyz.shape[:2]
    keep = np.ones((samples, n), dtype=bool)
    if samples > 2:
        d = np.diff(xyz, axis=0)  # (T, N, 3)
        straight = np.all(np.abs(d[1:] - d[:-1]) <= STRAIGHT_EPS, axis=2)  # (T-1, N)
        keep[1:-1] = ~straight
        keep[:: max(1, int(MAX_SEGMENT_S / tau + 1e-9))] = True
    steps = np.arange(samples)
    kept = []
    for uav in range(n):
        idx = np.flatnonzero(keep[:, uav])
        if len(idx) < samples:
            chord = np.column_stack([np.interp(steps, idx, xyz[idx, uav, a]) for a in range(3)])
            if np.max(np.abs(chord - xyz[:, uav, :])) > MERGE_TOLERANCE:
                idx = steps
        kept.append(idx)
    return kept


def show_specification(positions: np.ndarray, tau: float, *,
                       altitude: float = DEFAULT_ALTITUDE, start_time: float = 0.0,
                       limits: ShowLimits | None = None, title: str = "",
                       lights: list[LightKeys] | None = None) -> dict[str, Any]:
    """The ``show.json`` object of a Skybrush show flying `positions` (see the module doc).

    positions: (T+1, N, 2 or 3) float, m; tau: s; lights: each drone's light keys (None:
    white). `home` is the ground point (z = 0) below a drone's first position; the
    trajectory starts at that first position at t = 0.
    """
    xyz = show_positions(positions, altitude)
    t = np.round(show_times(len(xyz), tau, start_time), TIME_DECIMALS)
    rounded = np.round(xyz, POSITION_DECIMALS)
    limits = limits or ShowLimits()
    if lights is None:
        lights = white_keys(len(xyz), xyz.shape[1])
    drones = []
    for uav, idx in enumerate(keypoint_steps(xyz, tau)):
        points: list[list[Any]] = [
            [tk, pk, []] for tk, pk in zip(t[idx].tolist(), rounded[idx, uav].tolist(),
                                           strict=True)]
        x0, y0, _ = rounded[0, uav].tolist()
        drones.append({"type": "generic", "settings": {
            "name": drone_name(uav),
            "home": [x0, y0, 0.0],
            "trajectory": {"version": 1, "points": points},
            "lights": {"version": 1, "data": base64.b64encode(
                light_program(lights[uav], tau, start_time)).decode("ascii")},
        }})
    return {
        "version": 1,
        "settings": {"validation": {
            "minDistance": limits.min_distance,
            "maxVelocityXY": limits.max_horizontal_speed,
            "maxVelocityZ": limits.max_vertical_speed,
        }},
        "swarm": {"drones": drones},
        "environment": {"type": "outdoor"},
        "meta": {"title": title or "eospp flight"},
    }


def write_skyc(positions: np.ndarray, tau: float, path: str | Path, *,
               altitude: float = DEFAULT_ALTITUDE, limits: ShowLimits | None = None,
               title: str = "", lights: list[LightKeys] | None = None,
               start_time: float = 0.0) -> Path:
    """Write a Skybrush show (a ZIP holding ``show.json``) to `path`; same input, same bytes.

    positions: (T+1, N, 2 or 3) float, m; tau: s; lights: as for `show_specification`.
    """
    spec = show_specification(positions, tau, altitude=altitude, limits=limits, title=title,
                              lights=lights, start_time=start_time)
    data = json.dumps(spec, separators=(",", ":"), allow_nan=False).encode("utf-8")
    info = zipfile.ZipInfo("show.json", date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr(info, data, compresslevel=6)
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


def read_skyc(path: str | Path) -> dict[str, Any]:
    """The ``show.json`` object of a .skyc file (references to other members not resolved)."""
    try:
        with zipfile.ZipFile(path) as zf:
            spec = json.loads(zf.read("show.json").decode("utf-8"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a Skybrush show ({exc})") from None
    if not isinstance(spec, dict) or spec.get("version") != 1:
        raise ValueError(f"{path}: show.json version must be 1")
    return spec


def sample_show(spec: dict[str, Any], t: np.ndarray) -> np.ndarray:
    """Positions of every drone of a show at times `t`, along its straight segments.

    spec: a ``show.json`` object; t: (K,) float, s. Before the first point a drone is at its
    first point, after the last at its last. Returns (K, N, 3) float, m.
    """
    t = np.asarray(t, dtype=float)
    out = []
    for i, drone in enumerate(spec["swarm"]["drones"]):
        points = drone["settings"]["trajectory"]["points"]
        if any(len(p) > 2 and p[2] for p in points):
            raise ValueError(f"swarm.drones[{i}]: curved segments are not supported")
        tk = np.array([p[0] for p in points], dtype=float)
        pk = np.array([p[1] for p in points], dtype=float)
        out.append(np.column_stack([np.interp(t, tk, pk[:, a]) for a in range(3)]))
    return np.stack(out, axis=1)


def sample_show_colors(spec: dict[str, Any], t: np.ndarray) -> np.ndarray:
    """(K, N, 3) float: the colour of every drone of a show at times `t` (K,) s, played from
    its light bytecode (`lights.play_light_program`); a drone without lights is black."""
    out = []
    for drone in spec["swarm"]["drones"]:
        lights = drone["settings"].get("lights")
        code = base64.b64decode(lights["data"]) if lights else b"\x00"
        out.append(play_light_program(code, np.asarray(t, dtype=float)))
    return np.stack(out, axis=1)


# --- safety report --------------------------------------------------------------------------

class Approaches(NamedTuple):
    """How close the drones come: at each sample time, and over each step's straight motion."""

    sample_distance: np.ndarray  # (K,) float, m, the nearest two drones at t = k·τ
    sample_pairs: np.ndarray  # (K, 2) int, which two (i < j)
    step_distance: np.ndarray  # (K−1,) float, m, the least distance over step k's motion
    step_pairs: np.ndarray  # (K−1, 2) int, which two (i < j)
    step_fraction: np.ndarray  # (K−1,) float, when in step k, as a fraction of τ


def _first_closest(distance: np.ndarray, pairs: np.ndarray, when: np.ndarray) -> int:
    """Index of the smallest distance; ties to the earliest `when`, then the lowest pair."""
    tied = np.flatnonzero(distance == distance.min())
    return int(tied[np.lexsort((pairs[tied, 1], pairs[tied, 0], when[tied]))[0]])


def _slack(radius: np.ndarray | float, scale: float) -> np.ndarray | float:
    """A search radius widened by far more than the rounding of distances between points
    whose coordinates are up to `scale` m."""
    return radius * (1.0 + 1e-12) + 1e-12 * (1.0 + scale)


def _step_candidates(start: np.ndarray, end: np.ndarray, within: float) -> np.ndarray:
    """Every pair of drones that may come within `within` m over one step's straight motion.

    start, end: (N, 3) float, m. At any time of the step drone i is within h_i (half its
    displacement) of its segment's midpoint, so a pair can only come within `within` if
    their midpoints are within `within` + h_i + h_j. One k-d tree of the midpoints finds the
    pairs of drones moving at most `cap` (twice the median h) within `within` + 2·cap; each
    faster drone finds its own within `within` + 2·h_i, so one fast drone does not widen
    everyone's search. Returns (P, 2) int, i < j (a pair may be listed twice).
    """
    mid = 0.5 * (start + end)
    half = 0.5 * np.linalg.norm(end - start, axis=1)
    cap = 2.0 * float(np.median(half))
    scale = float(np.abs(mid).max())
    tree = cKDTree(mid)
    found = [tree.query_pairs(_slack(within + 2.0 * cap, scale), output_type="ndarray")]
    fast = np.flatnonzero(half > cap)
    if fast.size:
        near = tree.query_ball_point(mid[fast], _slack(within + 2.0 * half[fast], scale),
                                     return_sorted=False)
        j = np.concatenate([np.asarray(r, dtype=int) for r in near])
        i = np.repeat(fast, [len(r) for r in near])
        found.append(np.sort(np.column_stack([i, j])[i != j], axis=1))
    return np.concatenate(found).astype(int, copy=False)


def closest_approaches(xyz: np.ndarray) -> Approaches:
    """The nearest two drones at every sample and over every step, in closed form.

    xyz: (K, N, 3) float, m. A show flies straight lines at constant velocity between its
    samples, so over step k the distance of a pair is that of two linearly moving points,
    whose minimum is exact (`geometry.distance.closest_approach`). Only the pairs that may
    come closer than the nearer of the step's two sample minima are examined
    (`_step_candidates`, a k-d tree broad phase): O(N log N) a step, never N×N. Distances
    are inf and pairs −1 for N < 2.
    """
    samples, n = xyz.shape[:2]
    steps = max(samples - 1, 0)
    dist, pairs = np.full(samples, np.inf), np.full((samples, 2), -1, dtype=int)
    step_dist, step_pairs = np.full(steps, np.inf), np.full((steps, 2), -1, dtype=int)
    step_s = np.zeros(steps)
    if n < 2:
        return Approaches(dist, pairs, step_dist, step_pairs, step_s)
    own = np.arange(n)
    for k in range(samples):
        d, idx = cKDTree(xyz[k]).query(xyz[k], k=2)
        other = np.where(idx[:, 0] == own, idx[:, 1], idx[:, 0])  # coincident drones
        nearest = np.where(idx[:, 0] == own, d[:, 1], d[:, 0])
        i = int(np.argmin(nearest))
        dist[k] = nearest[i]
        pairs[k] = sorted((i, int(other[i])))
    for k in range(steps):
        cand = np.concatenate([pairs[k:k + 2],  # the samples' nearest: never an empty list
                               _step_candidates(xyz[k], xyz[k + 1], min(dist[k], dist[k + 1]))])
        rel0 = xyz[k, cand[:, 0]] - xyz[k, cand[:, 1]]
        rel1 = xyz[k + 1, cand[:, 0]] - xyz[k + 1, cand[:, 1]]
        s, swept = closest_approach(rel0, rel1 - rel0)
        best = _first_closest(swept, cand, s)
        step_dist[k], step_pairs[k], step_s[k] = swept[best], cand[best], s[best]
    return Approaches(dist, pairs, step_dist, step_pairs, step_s)


def _extreme(values: np.ndarray, times: np.ndarray, limit: float, unit: str) -> dict[str, Any]:
    """The largest of `values` (K, N) with its time and UAV, against `limit` (an upper one)."""
    if values.size == 0:
        return {"value": 0.0, "limit": limit, "unit": unit, "ok": True, "t": None, "step": None,
                "uav": None, "violations": 0}
    k, uav = np.unravel_index(int(np.argmax(values)), values.shape)
    worst = float(values[k, uav])
    return {"value": worst, "limit": limit, "unit": unit, "ok": worst <= limit,
            "t": float(times[k]), "step": int(k), "uav": int(uav),
            "violations": int(np.count_nonzero(np.any(values > limit, axis=1)))}


def _distance_check(approaches: Approaches, t: np.ndarray, tau: float,
                    limit: float) -> dict[str, Any]:
    """The min_distance check: over the steps' straight motion (at the samples for a run of
    no step); `violations` counts the steps (or samples) that come closer than `limit`."""
    a = approaches
    if a.step_distance.size:
        k = _first_closest(a.step_distance, a.step_pairs,
                           np.arange(len(a.step_distance)) + a.step_fraction)
        value, when = float(a.step_distance[k]), float(t[k] + a.step_fraction[k] * tau)
        uavs, spans = a.step_pairs[k], a.step_distance
    else:
        k = 0
        value, when, uavs, spans = float(a.sample_distance[0]), float(t[0]), \
            a.sample_pairs[0], a.sample_distance
    return {"value": value, "limit": limit, "unit": "m", "ok": bool(value >= limit),
            "t": when, "step": k, "uavs": uavs.tolist(),
            "violations": int(np.count_nonzero(spans < limit))}


def safety_report(positions: np.ndarray, tau: float, limits: ShowLimits | None = None, *,
                  altitude: float = DEFAULT_ALTITUDE) -> dict[str, Any]:
    """The show safety checks of a flight, as a JSON-ready dict.

    positions: (T+1, N, 2 or 3) float, m; tau: s.
    - min_distance: smallest distance between two drones over the straight constant-velocity
      motion of every step (the show flies straight lines between its samples), in closed
      form (`closest_approaches`); `t` is the exact time of the closest approach and `step`
      the step holding it; `violations` counts the steps that come closer than the limit.
    - max_horizontal_speed, max_vertical_speed: |v_xy|, |v_z| of v = Δp/τ over each step,
      reported at the step's start time.
    - max_acceleration: |Δv|/τ at each sample time, the show starting and ending at rest.
    Each gives the extreme, its time, step and UAV ids (indices in the run), whether it keeps
    the limit (`ok`), and `violations`, the number of samples or steps that break it. Ties go
    to the earliest time, then the lowest UAV id. `series` holds the per-sample extremes and
    `min_distance_over_step` the least distance over each step (T,); `failures` a sentence
    for each check that breaks its limit, and `ok` whether there is none.
    """
    limits = limits or ShowLimits()
    xyz = show_positions(positions, altitude)
    t = show_times(len(xyz), tau)
    n = xyz.shape[1]
    approaches = closest_approaches(xyz)
    vel = np.diff(xyz, axis=0) / tau  # (T, N, 3), m/s
    horizontal = np.hypot(vel[..., 0], vel[..., 1])  # (T, N)
    vertical = np.abs(vel[..., 2])  # (T, N)
    rest = np.zeros((1, n, 3))
    acc = np.linalg.norm(np.diff(np.concatenate([rest, vel, rest]), axis=0), axis=2) / tau

    if n < 2:
        distance = {"value": None, "limit": limits.min_distance, "unit": "m", "ok": True,
                    "t": None, "step": None, "uavs": None, "violations": 0}
    else:
        distance = _distance_check(approaches, t, tau, limits.min_distance)
    checks = {
        "min_distance": distance,
        "max_horizontal_speed": _extreme(horizontal, t, limits.max_horizontal_speed, "m/s"),
        "max_vertical_speed": _extreme(vertical, t, limits.max_vertical_speed, "m/s"),
        "max_acceleration": _extreme(acc, t, limits.max_acceleration, "m/s²"),
    }

    def per_sample(values: np.ndarray) -> list[float]:
        return np.max(values, axis=1).tolist() if values.size else []

    report = {
        "ok": all(c["ok"] for c in checks.values()),
        "uavs": n,
        "steps": len(xyz) - 1,
        "tau": float(tau),
        "duration": float(t[-1]),
        "limits": asdict(limits),
        "checks": checks,
        "series": {
            "t": t.tolist(),
            "min_distance": approaches.sample_distance.tolist() if n >= 2 else [],
            "min_distance_over_step": approaches.step_distance.tolist() if n >= 2 else [],
            "max_horizontal_speed": per_sample(horizontal),
            "max_vertical_speed": per_sample(vertical),
            "max_acceleration": per_sample(acc),
        },
    }
    report["failures"] = check_failures(report)
    return report


_CHECK_ROWS = (  # key, label, comparison shown beside the limit
    ("min_distance", "minimum distance", "≥"),
    ("max_horizontal_speed", "horizontal speed", "≤"),
    ("max_vertical_speed", "vertical speed", "≤"),
    ("max_acceleration", "acceleration", "≤"),
)


def _who(check: dict[str, Any]) -> str:
    who = check.get("uavs", check.get("uav"))
    return "–" if who is None else ", ".join(map(str, who)) if isinstance(who, list) \
        else str(who)


def check_failures(report: dict[str, Any]) -> list[str]:
    """One sentence per check of `report` that breaks its limit (empty when all keep it)."""
    out = []
    for key, label, cmp in _CHECK_ROWS:
        c = report["checks"][key]
        if not c["ok"]:
            out.append(f"{label} {c['value']:.3f} {c['unit']} at t = {c['t']:.2f} s "
                       f"(UAV {_who(c)}) breaks the limit {cmp} {c['limit']:g} {c['unit']}")
    return out


def safety_markdown(report: dict[str, Any], title: str = "") -> str:
    """The safety report as a Markdown page: the verdict and why, one table row per check;
    `title` (a scenario's name may hold anything) is shown as text (`markdown_text`)."""
    lines = [f"# Show safety report{': ' + markdown_text(title) if title else ''}", "",
             f"{report['uavs']} UAVs, {report['steps']} steps of {report['tau']:g} s "
             f"({report['duration']:.1f} s). Verdict: **{'PASS' if report['ok'] else 'FAIL'}**.",
             ""]
    if report["failures"]:
        lines += ["Why:", "", *(f"- {f}." for f in report["failures"]), ""]
    lines += ["| check | limit | worst | at t (s) | UAV | verdict |", "|---|---|---|---|---|---|"]
    samples = report["steps"] + 1
    for key, label, cmp in _CHECK_ROWS:
        c = report["checks"][key]
        worst = "–" if c["value"] is None else f"{c['value']:.3f} {c['unit']}"
        at = "–" if c["t"] is None else f"{c['t']:.2f}"
        total = {"min_distance": report["steps"] or samples,
                 "max_acceleration": samples}.get(key, report["steps"])
        verdict = "ok" if c["ok"] else f"**breaks it** ({c['violations']} of {total})"
        lines.append(f"| {label} | {cmp} {c['limit']:g} {c['unit']} | {worst} | {at} | "
                     f"{_who(c)} | {verdict} |")
    lines += ["", *holds_markdown(report.get("holds", {"holds": []}))]
    lines += ["Distances over the straight constant-velocity motion between the sample "
              "times t = step·τ (what the show flies), in closed form: the worst is the "
              "closest approach at any time, and the count is of steps; speeds v = Δp/τ over "
              "each step, at its start time; acceleration |Δv|/τ at each sample time, "
              "starting and ending at rest. A run that the simulator recorded as a collision "
              "or with safety violations (a step closer than d_uav to another UAV or d_obs "
              "to an obstacle) never passes, whatever these limits. UAV ids are indices in "
              "the run (drone_000, ...). The default limits are those of drone-show tools; "
              "the EOSPP scenarios fly with d_uav = 1.5 m, so a 3 m minimum distance flags "
              "them. Set `ShowLimits` to check against your own.", ""]
    return "\n".join(lines)


def _run_title(result: RunResult) -> str:
    seed = "" if result.seed is None else f", seed {result.seed}"
    return f"{result.scenario}, planner {result.planner}{seed}, {result.outcome}"


def run_altitude(result: RunResult, altitude: float | None = None) -> float:
    """The height a 2-D run is exported at: `altitude` when given, else the run's own
    `[plant] altitude` (DEFAULT_ALTITUDE for a record that holds none)."""
    if altitude is not None:
        return float(altitude)
    return DEFAULT_ALTITUDE if result.altitude is None else float(result.altitude)


def show_safety(result: RunResult, limits: ShowLimits | None = None, *,
                altitude: float | None = None) -> dict[str, Any]:
    """The show safety checks of a run (see `safety_report`) and what the simulator
    recorded (`run`: outcome, collision, safety violations). A run that ended in a
    collision or has a safety violation fails whatever the show limits; `failures` says
    why the verdict is FAIL, a sentence each."""
    report = safety_report(result.positions, result.tau, limits,
                           altitude=run_altitude(result, altitude))
    bad = violations(result)
    collided = result.outcome == Outcome.COLLISION
    report["run"] = {"outcome": str(result.outcome), "collision": result.collision or None,
                     "safety_violations": int(bad.sum()),
                     "first_violation_step": int(np.argmax(bad)) if bad.any() else None,
                     "d_uav": float(result.d_uav), "d_obs": float(result.d_obs)}
    report["holds"] = hold_report(result)
    homes = np.unique(np.round(result.positions[0, :, :2], POSITION_DECIMALS), axis=0)
    if len(homes) < result.positions.shape[1]:  # a run that starts stacked in the air
        report["failures"].append(
            f"{result.positions.shape[1] - len(homes)} drone(s) share a home (the ground "
            "point below the first position) with another: a show takes off from a home "
            "each ([show.takeoff])")
    if collided:
        report["failures"].insert(0, "the simulator recorded a collision: "
                                  f"{result.collision or 'no detail recorded'}")
    if bad.any():
        report["failures"].insert(int(collided), (
            f"the simulator recorded {int(bad.sum())} step(s) with safety violations, the "
            f"first at step {int(np.argmax(bad))} (closer than d_uav = {result.d_uav:g} m "
            f"to another UAV or d_obs = {result.d_obs:g} m to an obstacle)"))
    report["ok"] = not report["failures"]
    return report


def write_safety_report(result: RunResult, out_dir: str | Path,
                        limits: ShowLimits | None = None, *,
                        altitude: float | None = None) -> list[Path]:
    """Write ``safety.json``, ``safety.md`` and ``safety.png`` (the page a show team files:
    `figures.plot_safety`) into `out_dir`; returns their paths."""
    from eospp.results.figures import plot_safety

    report = show_safety(result, limits, altitude=altitude)
    out = Path(out_dir)
    atomic_write_json(out / "safety.json", report)
    atomic_write_text(out / "safety.md", safety_markdown(report, _run_title(result)))
    save_figure(plot_safety(report, _run_title(result)), out / "safety.png")
    return [out / "safety.json", out / "safety.md", out / "safety.png"]


# --- one call for the command line ----------------------------------------------------------

def export_run(result: RunResult, out_dir: str | Path, formats: str | Iterable[str], *,
               altitude: float | None = None, limits: ShowLimits | None = None,
               colors: np.ndarray | None = None, start_time: float = 0.0) -> list[Path]:
    """Export the flown trajectories of `result` into `out_dir` in `formats` (csv, skyc,
    skybrush-csv, crazyflie).

    csv: ``out_dir/csv/drone_000.csv``, ...; skyc: ``out_dir/show.skyc`` (with `limits` as
    its validation settings); skybrush-csv: ``out_dir/skybrush.zip``; crazyflie:
    ``out_dir/crazyflie/drone_000_0.csv``, ... and ``fit.json``. `colors` are the target
    points' colours ((K·N, 3) float, NaN: none; `lights.target_colors`), None: every drone
    white. A 2-D run flies at `altitude` (default: its own `[plant] altitude`,
    `run_altitude`); the files' times start at `start_time` (s, the show time of the
    first sample, `[show] start_time`; the Crazyflie pieces are relative). An unknown
    format is a ValueError naming it, and a subfolder being a
    symbolic link or a file is a `FolderRefused` naming it, both raised before anything is
    written. Returns the paths written.
    """
    chosen = parse_formats(formats)
    out = Path(out_dir)
    height = run_altitude(result, altitude)
    csv_dir = own_folder(out / CSV_FOLDER, create=False) if "csv" in chosen else None
    cf_dir = own_folder(out / CRAZYFLIE_FOLDER, create=False) if "crazyflie" in chosen \
        else None
    xyz = show_positions(result.positions, height)
    t = np.round(show_times(len(xyz), result.tau), TIME_DECIMALS)
    keys = light_keys(result, colors)
    rgb = sample_colors(keys, len(xyz))
    names = [drone_name(uav) for uav in range(xyz.shape[1])]
    paths: list[Path] = []
    if csv_dir is not None:
        paths += write_csv(xyz, result.tau, csv_dir, colors=rgb, start_time=start_time)
    if "skyc" in chosen:
        paths.append(write_skyc(xyz, result.tau, out / SKYC_NAME, limits=limits,
                                title=_run_title(result), lights=keys, start_time=start_time))
    if "skybrush-csv" in chosen:
        shown = np.round(show_times(len(xyz), result.tau, start_time), TIME_DECIMALS)
        paths.append(write_skybrush_csv(xyz, shown, rgb, names, out / SKYBRUSH_CSV_NAME))
    if cf_dir is not None:
        paths += write_crazyflie(xyz, t, names, cf_dir, legs=result.legs())
    return paths
