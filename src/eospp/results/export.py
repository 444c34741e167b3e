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
its constant positions are what it flies. A landed 3D show's files and its safety report
end with its touch-down on the landing points (`eospp.results.touchdown.show_flight`).

The CSV and ``show.skyc`` files are `eospp.results.show_files`' (its docstring gives the
structure of ``show.json``), the safety report `eospp.results.safety_report`'s; their names
are importable from here too.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from eospp.results.crazyflie import CRAZYFLIE_FOLDER, write_crazyflie
from eospp.results.files import own_folder
from eospp.results.formats import CSV_FOLDER
from eospp.results.formats import EXPORT_FORMATS as EXPORT_FORMATS
from eospp.results.formats import parse_formats as parse_formats
from eospp.results.lights import light_keys, sample_colors
from eospp.results.safety_report import (
    Approaches,
    check_failures,
    closest_approaches,
    safety_markdown,
    safety_report,
    show_safety,
    write_safety_report,
)
from eospp.results.show_files import (
    CSV_HEADER,
    DEFAULT_ALTITUDE,
    MAX_SEGMENT_S,
    MERGE_TOLERANCE,
    POSITION_DECIMALS,
    SKYC_NAME,
    STRAIGHT_EPS,
    TIME_DECIMALS,
    ShowLimits,
    ShowTrajectories,
    drone_files,
    drone_name,
    keypoint_steps,
    read_csv_dir,
    read_skyc,
    run_altitude,
    run_title,
    sample_show,
    sample_show_colors,
    show_positions,
    show_specification,
    show_times,
    write_csv,
    write_skyc,
)
from eospp.results.skybrush import SKYBRUSH_CSV_NAME, write_skybrush_csv
from eospp.results.touchdown import show_flight
from eospp.world.record import RunResult

__all__ = [  # the show files' and the safety report's names are importable from here
    "CSV_HEADER",
    "DEFAULT_ALTITUDE",
    "EXPORT_FORMATS",
    "MAX_SEGMENT_S",
    "MERGE_TOLERANCE",
    "POSITION_DECIMALS",
    "SKYC_NAME",
    "STRAIGHT_EPS",
    "TIME_DECIMALS",
    "Approaches",
    "ShowLimits",
    "ShowTrajectories",
    "check_failures",
    "closest_approaches",
    "drone_files",
    "drone_name",
    "export_run",
    "keypoint_steps",
    "parse_formats",
    "read_csv_dir",
    "read_skyc",
    "run_altitude",
    "run_title",
    "safety_markdown",
    "safety_report",
    "sample_show",
    "sample_show_colors",
    "show_positions",
    "show_safety",
    "show_specification",
    "show_times",
    "write_csv",
    "write_safety_report",
    "write_skyc",
]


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
    flight = show_flight(result, limits, height)
    xyz = flight.positions
    t = np.round(show_times(len(xyz), result.tau), TIME_DECIMALS)
    keys = light_keys(result, colors)
    rgb = sample_colors(keys, len(xyz))
    names = [drone_name(uav) for uav in range(xyz.shape[1])]
    paths: list[Path] = []
    if csv_dir is not None:
        paths += write_csv(xyz, result.tau, csv_dir, colors=rgb, start_time=start_time)
    if "skyc" in chosen:
        paths.append(write_skyc(xyz, result.tau, out / SKYC_NAME, limits=limits,
                                title=run_title(result), lights=keys, start_time=start_time))
    if "skybrush-csv" in chosen:
        shown = np.round(show_times(len(xyz), result.tau, start_time), TIME_DECIMALS)
        paths.append(write_skybrush_csv(xyz, shown, rgb, names, out / SKYBRUSH_CSV_NAME))
    if cf_dir is not None:
        paths += write_crazyflie(xyz, t, names, cf_dir, legs=flight.legs)
    return paths
