"""The files of one run: trajectory.npz (the run record, by its schema), metrics.json, the
figures and the replay, each written atomically (`eospp.results.files`)."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path
from typing import Any

import numpy as np

from eospp.results.files import atomic_write_bytes, atomic_write_json, save_figure
from eospp.results.metrics import result_summary
from eospp.world.record import Kind, Outcome, RunResult, fields_of, foreign_fields


def trajectory_arrays(result: RunResult) -> dict[str, np.ndarray]:
    """The arrays of a run, as stored in its NPZ file: every `RunResult` field by the
    schema (`eospp.world.record`), scalars as 0-d arrays (None as the field's sentinel);
    no object arrays, so nothing is ever unpickled."""
    arrays = {}
    for f in fields_of():
        value = getattr(result, f.name)
        if value is None and (f.metadata["kind"] != Kind.SCALAR or f.metadata["optional"]):
            continue  # an optional array or value the record does not hold
        if f.metadata["kind"] == Kind.SCALAR:
            value = f.metadata["none"] if value is None else value
            arrays[f.name] = np.array(str(value) if f.metadata["type"] is Outcome else value)
        else:
            arrays[f.name] = np.asarray(value)
    arrays["interrupted"] = np.array(result.interrupted)  # for readers of the file alone
    return arrays


def save_trajectory(result: RunResult, path: str | Path) -> None:
    buf = io.BytesIO()
    # numpy's stubs: mypy matches the ** mapping against allow_pickle: bool as well
    np.savez_compressed(buf, **trajectory_arrays(result))  # type: ignore[arg-type]
    atomic_write_bytes(path, buf.getvalue())


def load_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trajectory NPZ written by eospp (never unpickles anything)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def load_result(path: str | Path) -> RunResult:
    """Rebuild the RunResult saved by `save_trajectory`; raises ValueError naming the file
    when it is not one (a field missing or of the wrong shape)."""
    try:
        a = load_trajectory(path)
    except (OSError, ValueError, EOFError) as exc:
        raise ValueError(f"{path}: not a trajectory file ({exc})") from None
    values: dict[str, Any] = {}
    for f in fields_of():
        if f.name not in a:
            if f.default is not dataclasses.MISSING:
                continue
            raise ValueError(f"{path}: not a trajectory file (no {f.name!r})")
        value: Any = a[f.name]
        if f.metadata["kind"] == Kind.SCALAR:
            value = f.metadata["type"](value.item() if value.ndim == 0 else value)
            value = None if f.metadata["none"] is not None and value == f.metadata["none"] \
                else value
        values[f.name] = value
    try:
        result = RunResult(**values)
        _check_shapes(result)
        _check_values(result)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a trajectory file ({exc})") from None
    return result


def _check_shapes(r: RunResult) -> None:
    """Frame arrays have one row more than step arrays, and agree on N, M, C and the
    dimension D (the rows of bounds: 2 or 3; the 3D fields only in 3D)."""
    d = r.bounds.shape[0] if r.bounds.ndim == 2 else -1
    if d not in (2, 3):
        raise ValueError(f"bounds has shape {r.bounds.shape}, expected (2, 2) or (3, 2)")
    t, n, m = r.steps, r.positions.shape[1], len(r.obstacle_radii)
    expect = {"positions": (t + 1, n, d), "obstacle_centers": (t + 1, m, d),
              "assignment": (t + 1, n), "active": (t + 1, n), "levels": (t, n),
              "headings": (t, n), "wind": (t, d), "bounds": (d, 2), "elevations": (t, n)}
    if r.cylinder_radii is not None:
        c = len(r.cylinder_radii)
        expect.update(cylinder_centers=(c, 2), cylinder_radii=(c,), cylinder_z=(c, 2))
    # the schema differs by dimension (each field's `dimension`, `record.foreign_fields`)
    foreign = foreign_fields(d)
    held = [name for name in foreign if getattr(r, name) is not None]
    if held:
        raise ValueError(f"a {d}D record (bounds ({d}, 2)) has {', '.join(held)}, "
                         f"of the other dimension's records")
    if r.cylinder_radii is None and "cylinder_radii" not in foreign:  # C: even if 0
        raise ValueError(f"a {d}D record has no cylinder_radii")
    for f in fields_of(Kind.STEP):
        expect.setdefault(f.name, (t,))
    targets = r.target_points.shape  # every leg's target points, n per leg
    if len(targets) != 2 or targets[1] != d or targets[0] < n or targets[0] % max(n, 1):
        raise ValueError(f"target_points has shape {targets}, expected (k·{n}, {d})")
    for name, shape in expect.items():
        if getattr(r, name) is None:
            continue
        if getattr(r, name).shape != shape:
            raise ValueError(f"{name} has shape {getattr(r, name).shape}, expected {shape}")


def _check_values(r: RunResult) -> None:
    """The values a reader draws and measures from: finite positions, obstacles, targets
    and workspace (max > min), τ and the limits finite and > 0, radii >= 0, target indices
    in range (−1: dropped out), levels >= −1."""
    for name in ("positions", "obstacle_centers", "obstacle_radii", "target_points", "bounds",
                 "wind", "cylinder_centers", "cylinder_radii", "cylinder_z"):
        value = getattr(r, name)
        if value is not None and not np.isfinite(value).all():
            raise ValueError(f"{name} holds NaN or inf")
    for name in ("tau", "d_uav", "d_obs", "s_max", "arrival_tolerance"):
        value = getattr(r, name)
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    if not (r.bounds[:, 1] > r.bounds[:, 0]).all():
        raise ValueError("bounds must have max > min on every axis")
    for name in ("obstacle_radii", "cylinder_radii"):
        value = getattr(r, name)
        if value is not None and (value < 0.0).any():
            raise ValueError(f"{name} must be >= 0")
    targets = len(r.target_points)
    if r.assignment.size and (r.assignment.min() < -1 or r.assignment.max() >= targets):
        raise ValueError(f"assignment must index the {targets} target points (or be -1), "
                         f"got {int(r.assignment.min())}..{int(r.assignment.max())}")
    if r.levels.size and r.levels.min() < -1:
        raise ValueError(f"levels must be >= -1, got {int(r.levels.min())}")


def write_run(result: RunResult, out_dir: str | Path, extra: dict[str, Any] | None = None,
              figures: bool = True, colors: np.ndarray | None = None) -> dict[str, Any]:
    """Write trajectory.npz, metrics.json, the two figures and the browser replay
    (replay.html, with the drones' lights when `colors`, the target points' colours, are
    given: `eospp.results.lights.target_colors`) of one run into `out_dir`. A 3D run's
    trajectory.png is the 3D view with top and side projections (`plot_trajectory_3d`); its
    replay shows the top view with height as colour, or a side view
    (`eospp.results.replay`)."""
    from eospp.results.figures import plot_anytime, plot_trajectory
    from eospp.results.replay import write_replay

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
        write_replay(result, out / "replay.html", colors)
    return summary


def written_files(dimension: int, figures: bool = True) -> list[str]:
    """The names `write_run` writes for a run of that dimension (2 or 3: the same files)."""
    names = ["trajectory.npz", "metrics.json"]
    if figures:
        names += ["trajectory.png", "anytime.png", "replay.html"]
    return names
