"""Skybrush Studio's zipped CSV: one CSV file a drone in a ZIP, positions and colours.

Each member ``drone_000.csv``, ... holds the header ``Time_msec,x,y,z,Red,Green,Blue`` and
a row a sample: the time in ms (an integer when every sample time is a whole ms), the
position in m (0.1 mm), and the light's colour, 0-255 each. This is the file Skybrush
Studio for Blender's "Import Skybrush zipped CSV" reads (the member's name without
``.csv`` becomes the drone's name, members in natural order).
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from eospp.results.files import atomic_write_bytes

SKYBRUSH_CSV_HEADER = "Time_msec,x,y,z,Red,Green,Blue"
SKYBRUSH_CSV_NAME = "skybrush.zip"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed member date: the same run gives the same bytes


class SkybrushCSV(NamedTuple):
    """A zipped CSV read back: sample times, positions and colours of each drone."""

    names: list[str]
    t: np.ndarray  # (K,) float, s
    positions: np.ndarray  # (K, N, 3) float, m
    colors: np.ndarray  # (K, N, 3) int


def _millis(t: np.ndarray) -> list[str]:
    ms = np.asarray(t, dtype=float) * 1000.0
    whole = np.rint(ms)
    if np.all(np.abs(ms - whole) < 1e-6):
        return [str(int(v)) for v in whole]
    return [f"{v:.3f}" for v in ms]


def write_skybrush_csv(xyz: np.ndarray, t: np.ndarray, colors: np.ndarray, names: list[str],
                       path: str | Path) -> Path:
    """Write the zipped CSV of a show to `path`; same input, same bytes.

    xyz: (K, N, 3) float, m; t: (K,) float, s; colors: (K, N, 3) uint8; names: N member
    names without ``.csv``.
    """
    times = _millis(t)
    rounded = np.round(xyz, 4)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for uav, name in enumerate(names):
            p, c = rounded[:, uav].tolist(), colors[:, uav].tolist()
            rows = [f"{ms},{x:.4f},{y:.4f},{z:.4f},{r},{g},{b}"
                    for ms, (x, y, z), (r, g, b) in zip(times, p, c, strict=True)]
            info = zipfile.ZipInfo(f"{name}.csv", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, "\n".join([SKYBRUSH_CSV_HEADER, *rows]) + "\n", compresslevel=6)
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


def read_skybrush_csv(path: str | Path) -> SkybrushCSV:
    """Read a zipped CSV back, as Studio's importer does (header optional, colours
    optional: white); every drone must share one time axis here."""
    names, columns, times = [], [], None
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: not a zipped CSV ({exc})") from None
    with zf:
        for member in sorted(zf.namelist()):
            lines = zf.read(member).decode("ascii").splitlines()
            if lines and lines[0].lower().startswith(("time_msec", "time [msec]")):
                lines = lines[1:]
            table = np.array([[float(v) for v in line.split(",")] for line in lines if line],
                             dtype=float).reshape(-1, 7)
            t = table[:, 0] / 1000.0
            if times is None:
                times = t
            elif len(t) != len(times) or not np.array_equal(t, times):
                raise ValueError(f"{path}: {member} has other times than the first member")
            names.append(Path(member).stem)
            columns.append(table[:, 1:])
    if times is None:
        raise ValueError(f"{path}: no member")
    data = np.stack(columns, axis=1)
    return SkybrushCSV(names, times, data[..., :3], data[..., 3:].astype(int))
