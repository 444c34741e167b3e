"""Interactive replay of one run in the browser: one self-contained HTML file.

The page needs nothing but itself: the run is embedded as JSON, drawn by a small hand-written
canvas-2D script (replay.js beside this file) and styled by replay.css, both inlined. A
Content-Security-Policy of `default-src 'none'` makes the browser refuse any request the page
might try, so it works offline and leaks nothing; it runs only the one inline script, by its
SHA-256 hash, and allows no `<base>` (`base-uri 'none'`).

Why no plotting library: the page must work offline (no CDN), stay small, and redraw 1,000
UAVs at animation rate. Canvas 2D does all three with one path per kind of mark (every UAV
dot in one fill, every trail in one stroke); an SVG or DOM-per-UAV library would create
thousands of nodes a frame, and a WebGL one would add a few hundred kB for what is circles
and lines.

Positions are stored as integer millimetres (rounded, so drawn positions are within 0.5 mm
of the run's), headings to 1e-4 rad.

A 3D run is drawn from the top (x, y) by default, each UAV filled by its height z
(the colour bar spans the workspace's z range, in the top-view animation's
`HEIGHT_COLORMAP`), spheres as discs and buildings as their footprints shaded by their top height;
the page can switch to a side view (x-z or y-z), coloured by the hidden axis. Its data
adds "dimension" and the 3D fields (`_fields_3d`); a 2D page's data has exactly the
keys it had (version 1, no "dimension": the page reads its absence as 2).
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from eospp.results.files import atomic_write_text
from eospp.results.lights import light_keys
from eospp.results.metrics import violations
from eospp.world.record import RunResult

POSITION_SCALE = 1000  # stored positions are integer multiples of 1/POSITION_SCALE m (1 mm)
TRAIL_STEPS = 20  # steps of trail drawn behind each UAV
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)  # playback speeds, multiples of real time
VIEWS = (("xy", "top (x–y)"), ("xz", "side (x–z)"), ("yz", "side (y–z)"))  # 3D pages
PALETTE_SIZE = 32  # colours of the height scale: the page fills UAVs in one path per colour
CSP = ("default-src 'none'; script-src '{script}'; style-src 'unsafe-inline'; img-src data:; "
       "base-uri 'none'; form-action 'none'")  # {script}: the one inline script's hash


def content_security_policy(script: str) -> str:
    """The page's policy: no request of any kind, no <base> and no form target, and only the
    inline script whose text is exactly `script` runs (its SHA-256 hash, CSP level 2), so an
    injected script element would be refused even if the escaping missed one."""
    digest = base64.b64encode(hashlib.sha256(script.encode("utf-8")).digest()).decode("ascii")
    return CSP.format(script=f"sha256-{digest}")


def _millimetres(a: np.ndarray, field: str) -> list[int]:
    """(...) float, m -> flat list of int, mm; a non-finite coordinate is an error."""
    a = np.asarray(a, dtype=float)
    if not np.isfinite(a).all():
        raise ValueError(f"{field}: contains NaN or inf")
    return np.rint(a * POSITION_SCALE).astype(np.int64).ravel().tolist()


def _rounded(a: np.ndarray, decimals: int) -> list[float | None]:
    """(K,) float -> list rounded to `decimals`, None where not finite (JSON has no inf)."""
    a = np.asarray(a, dtype=float).ravel()
    return [float(v) if np.isfinite(v) else None for v in np.round(a, decimals)]


def _row_changes(rows: np.ndarray) -> list[list[Any]]:
    """(K, N) -> [[k, row k], ...] for k = 0 and every k whose row differs from row k-1.

    Assignment and `active` change rarely, so this keeps 1,000-UAV pages small."""
    rows = np.asarray(rows)
    changed = np.flatnonzero((rows[1:] != rows[:-1]).any(axis=1)) + 1
    return [[int(k), rows[k].tolist()] for k in [0, *changed.tolist()]]


def _palette(name: str, size: int) -> list[str]:
    """`size` colours of the matplotlib colormap `name`, evenly from 0 to 1, as "#rrggbb"."""
    import matplotlib as mpl

    rgb = np.rint(mpl.colormaps[name](np.linspace(0.0, 1.0, size))[:, :3] * 255).astype(int)
    return [f"#{r:02x}{g:02x}{b:02x}" for r, g, b in rgb]


def _fields_3d(result: RunResult) -> dict[str, Any]:
    """What a 3D page adds: the dimension, the commanded elevations (T, N) rad to 1e-4 (None
    where inactive; [] when the record has none), the C static vertical cylinders (centres
    (C, 2) and z ranges (C, 2) in mm, radii in m), the vertical speed limit (m/s or None)
    and the height colour scale (`PALETTE_SIZE` colours, low to high)."""
    from eospp.results.animation import HEIGHT_COLORMAP

    elevations = result.elevations if result.elevations is not None else np.zeros(0)
    radii = result.cylinder_radii if result.cylinder_radii is not None else np.zeros(0)
    centers = result.cylinder_centers if result.cylinder_centers is not None \
        else np.zeros((0, 2))
    z = result.cylinder_z if result.cylinder_z is not None else np.zeros((0, 2))
    return {
        "dimension": 3,
        "elevations": _rounded(elevations, 4),
        "c": int(radii.shape[0]),
        "cylinder_centers": _millimetres(centers, "cylinder_centers"),
        "cylinder_radii": [float(r) for r in radii],
        "cylinder_z": _millimetres(z, "cylinder_z"),
        "max_vertical_speed": (None if result.max_vertical_speed is None
                               else float(result.max_vertical_speed)),
        "palette": _palette(HEIGHT_COLORMAP, PALETTE_SIZE),
    }


def replay_data(result: RunResult, colors: np.ndarray | None = None) -> dict[str, Any]:
    """The JSON object the page draws from (plain lists, no NaN or inf). Positions,
    obstacle centres and targets are flat lists of D = 2 or 3 coordinates a point (mm);
    a 3D run adds `_fields_3d`. With `colors` (the target points' colours, (K·N, 3)
    float, NaN: none; `lights.target_colors`) it adds `target_colors` (3 a point, −1: none)
    and `lights`, each UAV's keyframes as [sample, r, g, b, ...] (`lights.light_keys`)."""
    steps, n = result.positions.shape[0] - 1, result.positions.shape[1]
    if result.levels.shape[0] != steps:
        raise ValueError(f"positions: {steps + 1} rows for {result.levels.shape[0]} steps")
    data = {
        "version": 1,
        "scenario": str(result.scenario), "planner": str(result.planner),
        "seed": result.seed, "outcome": str(result.outcome), "collision": str(result.collision),
        "steps": steps, "n": n, "m": int(result.obstacle_radii.shape[0]),
        "tau": float(result.tau), "d_uav": float(result.d_uav), "d_obs": float(result.d_obs),
        "s_max": float(result.s_max), "arrival_tolerance": float(result.arrival_tolerance),
        "bounds": result.bounds.tolist(), "scale": POSITION_SCALE, "trail": TRAIL_STEPS,
        "positions": _millimetres(result.positions, "positions"),
        "obstacles": _millimetres(result.obstacle_centers, "obstacle_centers"),
        "radii": [float(r) for r in result.obstacle_radii],
        "targets": _millimetres(result.target_points, "target_points"),
        "assignment": _row_changes(result.assignment.astype(np.int64)),
        "active": _row_changes(result.active.astype(np.int64)),
        "levels": np.asarray(result.levels, dtype=np.int64).ravel().tolist(),
        "headings": _rounded(result.headings, 4),
        "sum_distance": _rounded(result.sum_distance, 3),
        "min_separation": _rounded(result.min_separation, 4),
        "min_clearance": _rounded(result.min_clearance, 4),
        "violations": np.flatnonzero(violations(result)).tolist(),
        "wind_onset": result.wind_onset,
    }
    if result.dimension == 3:  # a 3D page adds its fields; a 2D page's stay version 1
        data.update(_fields_3d(result))
    if colors is not None and np.isfinite(colors).any():
        data["target_colors"] = np.where(np.isnan(colors), -1, colors).astype(int).ravel(
            ).tolist()
        data["lights"] = [np.column_stack([k.samples, k.rgb]).astype(int).ravel().tolist()
                          for k in light_keys(result, colors)]
    return data


def _script_safe_json(obj: Any) -> str:
    """JSON that cannot end its <script> element: `<`, `>` and `&` only occur inside JSON
    strings, where their \\u escapes mean the same."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _asset(name: str) -> str:
    text = resources.files("eospp.results").joinpath(name).read_text(encoding="utf-8")
    if "</script" in text.lower() or "</style" in text.lower() or "<!--" in text:
        raise RuntimeError(f"{name} would end the element it is inlined in")
    return text


def replay_html(result: RunResult, colors: np.ndarray | None = None) -> str:
    """The replay page of one run, as one HTML document (UTF-8, no external resource);
    `colors` as for `replay_data`."""
    title = html.escape(f"eospp replay: {result.scenario} · {result.planner}")
    speeds = "".join(
        f'<option value="{s:g}"{" selected" if s == 1.0 else ""}>{s:g}×</option>' for s in SPEEDS)
    views = "".join(f'<option value="{v}">{label}</option>' for v, label in VIEWS)
    script = f"\n{_asset('replay.js')}"  # the element's whole text, as hashed
    data = _script_safe_json(replay_data(result, colors))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{content_security_policy(script)}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>{title}</title>
<style>
{_asset("replay.css")}</style>
</head>
<body>
<header><h1 id="title"></h1><span id="summary"></span></header>
<main>
<div id="mapwrap"><canvas id="map"></canvas><canvas id="colorbar" hidden></canvas>
<div id="tip" hidden></div></div>
<aside id="side"><canvas id="anytime"></canvas><div id="details"></div>
<div id="violations"></div></aside>
</main>
<footer>
<button id="play" type="button">Play</button>
<label>speed <select id="speed">{speeds}</select></label>
<div id="timeline"><input id="slider" type="range" min="0" max="0" step="1" value="0"
 aria-label="step"><canvas id="marks"></canvas></div>
<span id="steplabel"></span>
<label id="viewbox" hidden>view <select id="projection">{views}</select></label>
<label><input id="trails" type="checkbox" checked> trails</label>
<label><input id="margins" type="checkbox" checked> margins</label>
<label><input id="curve" type="checkbox" checked> anytime curve</label>
<span id="fps"></span>
</footer>
<script type="application/json" id="eospp-data">{data}</script>
<script>{script}</script>
</body>
</html>
"""


def write_replay(result: RunResult, path: str | Path, colors: np.ndarray | None = None
                 ) -> None:
    """Write `replay_html(result, colors)` to `path` atomically (the old file or the whole
    new one)."""
    atomic_write_text(path, replay_html(result, colors))
