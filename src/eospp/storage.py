"""Writing results to disk atomically: write to a temporary file, then rename.

A file that exists under its final name is therefore always complete, whatever interrupts
the program (Ctrl-C, SIGKILL, a full disk).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from eospp.metrics import result_summary
from eospp.simulation import RunResult


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` so that `path` is either the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def save_figure(fig: Any, path: str | Path) -> None:
    """Save a matplotlib figure atomically; the format follows the file's suffix."""
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png")
    atomic_write_bytes(path, buf.getvalue())


def trajectory_arrays(result: RunResult) -> dict[str, np.ndarray]:
    """The arrays of a run, as stored in its NPZ file (no object arrays: no pickle)."""
    return {
        "positions": result.positions,
        "obstacle_centers": result.obstacle_centers,
        "obstacle_radii": result.obstacle_radii,
        "target_points": result.target_points,
        "assignment": result.assignment,
        "active": result.active,
        "levels": result.levels,
        "headings": result.headings,
        "wind": result.wind,
        "sum_distance": result.sum_distance,
        "generations": result.generations,
        "evaluations": result.evaluations,
        "plan_time": result.plan_time,
        "feasible": result.feasible,
        "min_separation": result.min_separation,
        "min_clearance": result.min_clearance,
        "tau": np.array(result.tau),
        "interrupted": np.array(result.interrupted),
        "outcome": np.array(result.outcome),
        # scalars that `load_result` needs to rebuild the RunResult (−1: None)
        "scenario": np.array(result.scenario),
        "planner": np.array(result.planner),
        "seed": np.array(-1 if result.seed is None else result.seed, dtype=np.int64),
        "wind_onset": np.array(-1 if result.wind_onset is None else result.wind_onset),
        "collision": np.array(result.collision),
        "d_uav": np.array(result.d_uav),
        "d_obs": np.array(result.d_obs),
        "s_max": np.array(result.s_max),
        "arrival_tolerance": np.array(result.arrival_tolerance),
        "bounds": np.asarray(result.extra.get("bounds", [[0.0, 60.0], [0.0, 60.0]]), dtype=float),
    }


def save_trajectory(result: RunResult, path: str | Path) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **trajectory_arrays(result))
    atomic_write_bytes(path, buf.getvalue())


def load_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trajectory NPZ written by eospp (never unpickles anything)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def load_result(path: str | Path) -> RunResult:
    """Rebuild the RunResult saved by `save_trajectory` (for figures of finished sweeps)."""
    a = load_trajectory(path)
    seed, onset = int(a["seed"]), int(a["wind_onset"])
    return RunResult(
        scenario=str(a["scenario"]), planner=str(a["planner"]),
        seed=None if seed < 0 else seed, outcome=str(a["outcome"]),
        steps=len(a["levels"]), tau=float(a["tau"]),
        positions=a["positions"], obstacle_centers=a["obstacle_centers"],
        obstacle_radii=a["obstacle_radii"], target_points=a["target_points"],
        assignment=a["assignment"], active=a["active"], levels=a["levels"],
        headings=a["headings"], wind=a["wind"], sum_distance=a["sum_distance"],
        generations=a["generations"], evaluations=a["evaluations"],
        plan_time=a["plan_time"], feasible=a["feasible"],
        min_separation=a["min_separation"], min_clearance=a["min_clearance"],
        wind_onset=None if onset < 0 else onset, collision=str(a["collision"]),
        d_uav=float(a["d_uav"]), d_obs=float(a["d_obs"]), s_max=float(a["s_max"]),
        arrival_tolerance=float(a["arrival_tolerance"]),
        extra={"bounds": a["bounds"].tolist()},
    )


def write_run(result: RunResult, out_dir: str | Path, extra: dict[str, Any] | None = None,
              figures: bool = True) -> dict[str, Any]:
    """Write trajectory.npz, metrics.json and the two figures of one run into `out_dir`."""
    from eospp.plots import plot_anytime, plot_trajectory

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = result_summary(result)
    if extra:
        summary.update(extra)
    save_trajectory(result, out / "trajectory.npz")
    atomic_write_json(out / "metrics.json", summary)
    if figures:
        save_figure(plot_trajectory(result), out / "trajectory.png")
        onsets = [result.wind_onset] if result.wind_onset is not None else []
        title = f"{result.scenario}: sum of distances per step"
        save_figure(plot_anytime({result.planner: [result.sum_distance]}, title=title,
                                 onsets=onsets), out / "anytime.png")
    return summary
