"""Flown trajectories for drone-show tools, and a show safety report (issue 13).

Files written into a run's output folder DIR:

- ``DIR/csv/drone_000.csv``, one file per UAV: header ``t,x,y,z``, one row per planning step,
  t = step·τ in s, positions in m (the layout drone-show executors read).
- ``DIR/show.skyc``: a Skybrush compiled show, a ZIP holding ``show.json`` (structure below).
- ``DIR/safety.json`` and ``DIR/safety.md``: minimum distance, horizontal and vertical speed
  and acceleration against settable limits, with the time and UAVs of each extreme.

A 2-D run (positions (T+1, N, 2)) flies at the constant height ``altitude`` (default 10 m,
a hover height); a 3-D run (T+1, N, 3) is exported with its flown z, as it is.
Every UAV is exported over the whole run: one that dropped out hovers where it stopped, and
its constant positions are what it flies.

``show.json`` follows the documented Skybrush show specification (version 1): ``version``,
``settings.validation`` (minDistance, maxVelocityXY, maxVelocityZ), ``swarm.drones[]`` of
type ``generic`` whose ``settings`` hold ``name``, ``home`` and ``trajectory`` =
``{version: 1, points: [[t, [x, y, z], []], ...]}``, where each point ends a straight segment
from the previous one (no Bézier control points), ``environment.type = "outdoor"`` and
``meta.title``. Consecutive steps of one constant-velocity straight motion are merged into one
segment; no segment is longer than 60 s (Skybrush compiles at most 65.5 s a segment).
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from eospp.results.files import atomic_write_bytes, atomic_write_json, atomic_write_text

if TYPE_CHECKING:
    from eospp.world.record import RunResult

EXPORT_FORMATS = ("csv", "skyc")
DEFAULT_ALTITUDE = 10.0  # m, height of a 2-D run in the exported show
CSV_HEADER = "t,x,y,z"
CSV_FOLDER = "csv"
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
    """Trajectories read back from a show file: sample times and positions."""

    t: np.ndarray  # (K,) float, s
    positions: np.ndarray  # (K, N, 3) float, m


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


def show_times(samples: int, tau: float) -> np.ndarray:
    """Sample times t = step·τ, (samples,) float, s."""
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"tau: must be a positive finite number, got {tau!r}")
    return np.arange(samples) * float(tau)


def parse_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """Export formats from "csv,skyc" or ["csv", "skyc"]; an unknown one is a ValueError."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    names = [str(f).strip().lower() for f in items if str(f).strip()]
    for name in names:
        if name not in EXPORT_FORMATS:
            raise ValueError(f"export: unknown format {name!r} "
                             f"(known: {', '.join(EXPORT_FORMATS)})")
    if not names:
        raise ValueError(f"export: no format given (known: {', '.join(EXPORT_FORMATS)})")
    return tuple(dict.fromkeys(names))


def drone_name(uav: int) -> str:
    """Name of UAV `uav` (its index in the run) in the exported files: drone_000, ..."""
    return f"drone_{uav:03d}"


# --- CSV ------------------------------------------------------------------------------------

def write_csv(positions: np.ndarray, tau: float, out_dir: str | Path, *,
              altitude: float = DEFAULT_ALTITUDE) -> list[Path]:
    """One CSV file per UAV in `out_dir` (drone_000.csv, ...): ``t,x,y,z``, a row per step.

    positions: (T+1, N, 2 or 3) float, m; tau: step length, s. Returns the paths written.
    """
    xyz = np.round(show_positions(positions, altitude), POSITION_DECIMALS)
    t = np.round(show_times(len(xyz), tau), TIME_DECIMALS)
    row = f"%.{TIME_DECIMALS}f,%.{POSITION_DECIMALS}f,%.{POSITION_DECIMALS}f," \
          f"%.{POSITION_DECIMALS}f"
    out = Path(out_dir)
    paths = []
    for uav in range(xyz.shape[1]):
        table = np.column_stack([t, xyz[:, uav, :]])
        body = "\n".join(row % tuple(r) for r in table.tolist())
        path = out / f"{drone_name(uav)}.csv"
        atomic_write_text(path, f"{CSV_HEADER}\n{body}\n")
        paths.append(path)
    return paths


def read_csv_dir(directory: str | Path) -> ShowTrajectories:
    """Read back the drone_*.csv files of `directory`, in name order; all share one time axis."""
    files = sorted(Path(directory).glob("drone_*.csv"))
    if not files:
        raise ValueError(f"{directory}: no drone_*.csv files")
    times, columns = None, []
    for path in files:
        with path.open(encoding="utf-8") as fh:
            header = fh.readline().strip().replace(" ", "")
            if header != CSV_HEADER:
                raise ValueError(f"{path}: header must be {CSV_HEADER!r}, got {header!r}")
            table = np.loadtxt(fh, delimiter=",", ndmin=2)
        if table.shape[1] != 4:
            raise ValueError(f"{path}: expected 4 columns, got {table.shape[1]}")
        if times is None:
            times = table[:, 0]
        elif len(table) != len(times) or not np.array_equal(table[:, 0], times):
            raise ValueError(f"{path}: times differ from {files[0].name}")
        columns.append(table[:, 1:])
    return ShowTrajectories(times, np.stack(columns, axis=1))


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
                       altitude: float = DEFAULT_ALTITUDE,
                       limits: ShowLimits | None = None, title: str = "") -> dict[str, Any]:
    """The ``show.json`` object of a Skybrush show flying `positions` (see the module doc).

    positions: (T+1, N, 2 or 3) float, m; tau: s. `home` is the ground point (z = 0) below a
    drone's first position; the trajectory starts at that first position at t = 0.
    """
    xyz = show_positions(positions, altitude)
    t = np.round(show_times(len(xyz), tau), TIME_DECIMALS)
    rounded = np.round(xyz, POSITION_DECIMALS)
    limits = limits or ShowLimits()
    drones = []
    for uav, idx in enumerate(keypoint_steps(xyz, tau)):
        points = [[tk, pk, []] for tk, pk in zip(t[idx].tolist(), rounded[idx, uav].tolist(),
                                                  strict=True)]
        x0, y0, _ = rounded[0, uav].tolist()
        drones.append({"type": "generic", "settings": {
            "name": drone_name(uav),
            "home": [x0, y0, 0.0],
            "trajectory": {"version": 1, "points": points},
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
               title: str = "") -> Path:
    """Write a Skybrush show (a ZIP holding ``show.json``) to `path`; same input, same bytes.

    positions: (T+1, N, 2 or 3) float, m; tau: s.
    """
    spec = show_specification(positions, tau, altitude=altitude, limits=limits, title=title)
    data = json.dumps(spec, separators=(",", ":"), allow_nan=False).encode("utf-8")
    info = zipfile.ZipInfo("show.json", date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr(info, data, compresslevel=9)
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


# --- safety report --------------------------------------------------------------------------

def _nearest_pairs(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the smallest distance between two drones and which two.

    xyz: (K, N, 3) float, m. Returns distances (K,) float, m (inf for N < 2) and pairs (K, 2)
    int (i < j; −1 for N < 2). A k-d tree per sample: O(N log N), never the N×N matrix.
    """
    samples, n = xyz.shape[:2]
    dist = np.full(samples, np.inf)
    pairs = np.full((samples, 2), -1, dtype=int)
    if n < 2:
        return dist, pairs
    own = np.arange(n)
    for k in range(samples):
        d, idx = cKDTree(xyz[k]).query(xyz[k], k=2)
        other = np.where(idx[:, 0] == own, idx[:, 1], idx[:, 0])  # coincident drones
        nearest = np.where(idx[:, 0] == own, d[:, 1], d[:, 0])
        i = int(np.argmin(nearest))
        dist[k] = nearest[i]
        pairs[k] = sorted((i, int(other[i])))
    return dist, pairs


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


def safety_report(positions: np.ndarray, tau: float, limits: ShowLimits | None = None, *,
                  altitude: float = DEFAULT_ALTITUDE) -> dict[str, Any]:
    """The show safety checks of a flight, as a JSON-ready dict.

    positions: (T+1, N, 2 or 3) float, m; tau: s.
    - min_distance: smallest distance between two drones at the sample times t = k·τ.
    - max_horizontal_speed, max_vertical_speed: |v_xy|, |v_z| of v = Δp/τ over each step,
      reported at the step's start time.
    - max_acceleration: |Δv|/τ at each sample time, the show starting and ending at rest.
    Each gives the extreme, its time, step and UAV ids (indices in the run), whether it keeps
    the limit (`ok`), and `violations`, the number of samples or steps that break it. Ties go
    to the earliest time, then the lowest UAV id. `series` holds the per-sample extremes.
    """
    limits = limits or ShowLimits()
    xyz = show_positions(positions, altitude)
    t = show_times(len(xyz), tau)
    n = xyz.shape[1]
    dist, pairs = _nearest_pairs(xyz)
    vel = np.diff(xyz, axis=0) / tau  # (T, N, 3), m/s
    horizontal = np.hypot(vel[..., 0], vel[..., 1])  # (T, N)
    vertical = np.abs(vel[..., 2])  # (T, N)
    rest = np.zeros((1, n, 3))
    acc = np.linalg.norm(np.diff(np.concatenate([rest, vel, rest]), axis=0), axis=2) / tau

    if n < 2:
        distance = {"value": None, "limit": limits.min_distance, "unit": "m", "ok": True,
                    "t": None, "step": None, "uavs": None, "violations": 0}
    else:
        k = int(np.argmin(dist))
        distance = {"value": float(dist[k]), "limit": limits.min_distance, "unit": "m",
                    "ok": bool(dist[k] >= limits.min_distance), "t": float(t[k]), "step": k,
                    "uavs": pairs[k].tolist(),
                    "violations": int(np.count_nonzero(dist < limits.min_distance))}
    checks = {
        "min_distance": distance,
        "max_horizontal_speed": _extreme(horizontal, t, limits.max_horizontal_speed, "m/s"),
        "max_vertical_speed": _extreme(vertical, t, limits.max_vertical_speed, "m/s"),
        "max_acceleration": _extreme(acc, t, limits.max_acceleration, "m/s²"),
    }

    def per_sample(values: np.ndarray) -> list[float]:
        return np.max(values, axis=1).tolist() if values.size else []

    return {
        "ok": all(c["ok"] for c in checks.values()),
        "uavs": n,
        "steps": len(xyz) - 1,
        "tau": float(tau),
        "duration": float(t[-1]),
        "limits": asdict(limits),
        "checks": checks,
        "series": {
            "t": t.tolist(),
            "min_distance": dist.tolist() if n >= 2 else [],
            "max_horizontal_speed": per_sample(horizontal),
            "max_vertical_speed": per_sample(vertical),
            "max_acceleration": per_sample(acc),
        },
    }


_CHECK_ROWS = (  # key, label, comparison shown beside the limit
    ("min_distance", "minimum distance", "≥"),
    ("max_horizontal_speed", "horizontal speed", "≤"),
    ("max_vertical_speed", "vertical speed", "≤"),
    ("max_acceleration", "acceleration", "≤"),
)


def safety_markdown(report: dict[str, Any], title: str = "") -> str:
    """The safety report as a Markdown page: one table row per check."""
    lines = [f"# Show safety report{': ' + title if title else ''}", "",
             f"{report['uavs']} UAVs, {report['steps']} steps of {report['tau']:g} s "
             f"({report['duration']:.1f} s). Verdict: **{'PASS' if report['ok'] else 'FAIL'}**.",
             "", "| check | limit | worst | at t (s) | UAV | verdict |",
             "|---|---|---|---|---|---|"]
    samples = report["steps"] + 1
    for key, label, cmp in _CHECK_ROWS:
        c = report["checks"][key]
        who = c.get("uavs", c.get("uav"))
        who = "–" if who is None else ", ".join(map(str, who)) if isinstance(who, list) else who
        worst = "–" if c["value"] is None else f"{c['value']:.3f} {c['unit']}"
        at = "–" if c["t"] is None else f"{c['t']:.2f}"
        total = samples if key in ("min_distance", "max_acceleration") else report["steps"]
        verdict = "ok" if c["ok"] else f"**breaks it** ({c['violations']} of {total})"
        lines.append(f"| {label} | {cmp} {c['limit']:g} {c['unit']} | {worst} | {at} | {who} "
                     f"| {verdict} |")
    lines += ["", "Distances at the sample times t = step·τ (the show flies straight lines "
              "between them); speeds v = Δp/τ over each step, at its start time; acceleration "
              "|Δv|/τ at each sample time, starting and ending at rest. UAV ids are indices in "
              "the run (drone_000, ...). The default limits are those of drone-show tools; "
              "the EOSPP scenarios fly with d_uav = 1.5 m, so a 3 m minimum distance flags "
              "them. Set `ShowLimits` to check against your own.", ""]
    return "\n".join(lines)


def _run_title(result: RunResult) -> str:
    seed = "" if result.seed is None else f", seed {result.seed}"
    return f"{result.scenario}, planner {result.planner}{seed}, {result.outcome}"


def show_safety(result: RunResult, limits: ShowLimits | None = None, *,
                altitude: float = DEFAULT_ALTITUDE) -> dict[str, Any]:
    """The show safety checks of a run (see `safety_report`)."""
    return safety_report(result.positions, result.tau, limits, altitude=altitude)


def write_safety_report(result: RunResult, out_dir: str | Path,
                        limits: ShowLimits | None = None, *,
                        altitude: float = DEFAULT_ALTITUDE) -> list[Path]:
    """Write ``safety.json`` and ``safety.md`` into `out_dir`; returns their paths."""
    report = show_safety(result, limits, altitude=altitude)
    out = Path(out_dir)
    atomic_write_json(out / "safety.json", report)
    atomic_write_text(out / "safety.md", safety_markdown(report, _run_title(result)))
    return [out / "safety.json", out / "safety.md"]


# --- one call for the command line ----------------------------------------------------------

def export_run(result: RunResult, out_dir: str | Path, formats: str | Iterable[str], *,
               altitude: float = DEFAULT_ALTITUDE,
               limits: ShowLimits | None = None) -> list[Path]:
    """Export the flown trajectories of `result` into `out_dir` in `formats` (csv, skyc).

    csv: ``out_dir/csv/drone_000.csv``, ...; skyc: ``out_dir/show.skyc`` (with `limits` as
    its validation settings). An unknown format is a ValueError naming it, raised before
    anything is written. Returns the paths written.
    """
    chosen = parse_formats(formats)
    out = Path(out_dir)
    paths: list[Path] = []
    if "csv" in chosen:
        paths += write_csv(result.positions, result.tau, out / CSV_FOLDER, altitude=altitude)
    if "skyc" in chosen:
        paths.append(write_skyc(result.positions, result.tau, out / SKYC_NAME,
                                altitude=altitude, limits=limits, title=_run_title(result)))
    return paths
