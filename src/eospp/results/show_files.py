"""The show files of a run: the flown trajectories as one CSV per drone and as a Skybrush
compiled show (``show.skyc``), written and read back (`eospp.results.export` states the
folder's layout and `export_run` writes it).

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
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from eospp.geometry.lift import lifted
from eospp.results.files import atomic_write_bytes, atomic_write_text
from eospp.results.lights import LightKeys, light_program, play_light_program, white_keys
from eospp.world.record import RunResult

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
    if p.shape[2] == 2 and not math.isfinite(altitude):  # (a 3D run's z is its own)
        raise ValueError(f"altitude: must be finite, got {altitude!r}")
    return lifted(p, altitude)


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


def run_title(result: RunResult) -> str:
    """A run's one-line title in the show files and the safety report."""
    seed = "" if result.seed is None else f", seed {result.seed}"
    return f"{result.scenario}, planner {result.planner}{seed}, {result.outcome}"


def run_altitude(result: RunResult, altitude: float | None = None) -> float:
    """The height a 2-D run is exported at: `altitude` when given, else the run's own
    `[plant] altitude` (DEFAULT_ALTITUDE for a record that holds none)."""
    if altitude is not None:
        return float(altitude)
    return DEFAULT_ALTITUDE if result.altitude is None else float(result.altitude)
