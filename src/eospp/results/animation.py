"""Animations of one run (2D): the swarm, its targets and the obstacles, step by step.

`animate(result, out_dir)` writes `animation.gif` (Pillow, through matplotlib's PillowWriter)
and `animation.mp4` when an ffmpeg executable is found (the `animate` extra's imageio-ffmpeg,
else one on PATH). The figure's artists are made once and only their data change per frame;
what never changes (axes, ticks, legend, targets) is rendered once and pasted under each
frame, so a frame renders only what moves. Long runs are subsampled (`frame_steps`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch

from eospp.geometry import lift
from eospp.results.figures import _STYLE
from eospp.results.files import publish
from eospp.results.lights import light_keys, sample_colors
from eospp.world.record import RunResult

if TYPE_CHECKING:
    from matplotlib.animation import AbstractMovieWriter
    from matplotlib.artist import Artist
    from matplotlib.typing import RcKeyType

_log = logging.getLogger(__name__)

FORMATS = ("gif", "mp4")
DEFAULT_MAX_FRAMES = 150  # a 500-step run is shown every 3-4 steps
DEFAULT_FPS = 10.0  # frames/s: twice real time at tau = 0.2 s when no step is skipped
TRAIL_STEPS = 15  # steps of executed path drawn behind each UAV (3 s at tau = 0.2 s)
HOLD_SECONDS = 1.5  # s, the last frame (with the outcome) stays this long
FIGURE_SIZE = 4.5  # inches, square
# 450 x 450 pixels: small GIFs, and even sides, so the h264 writer keeps the figure's size
# (the pasted static layer must be exactly one frame's pixels)
DPI = 100
WIND_ARROW = 0.12  # longest wind arrow, as a fraction of the workspace's shorter side
HEIGHT_COLORMAP = "plasma"  # a 3D run's UAV fill by height z (the browser replay's too)
OUTCOME_COLORS = {"success": "tab:green", "collision": "tab:red", "timeout": "tab:orange"}


def frame_steps(steps: int, max_frames: int = DEFAULT_MAX_FRAMES) -> np.ndarray:
    """The step shown by each frame: (F,) int, increasing, from 0 to `steps` inclusive.

    Every step when the `steps + 1` states fit in `max_frames`; otherwise exactly
    `max_frames` evenly spaced ones, frame k showing step floor(k * steps / (max_frames - 1)),
    so the start (0) and the end (`steps`) are always shown and no step twice.
    """
    if steps < 0:
        raise ValueError(f"steps: must be >= 0, got {steps}")
    if max_frames < 2:
        raise ValueError(f"max_frames: must be >= 2, got {max_frames}")
    if steps + 1 <= max_frames:
        return np.arange(steps + 1)
    return np.arange(max_frames) * steps // (max_frames - 1)


@dataclass(frozen=True)
class Frame:
    """What one frame draws: the world after `step` steps."""

    step: int
    time: float  # s, step * tau
    positions: np.ndarray  # (N, 2) float, m (x, y: a 3D run seen from the top)
    active: np.ndarray  # (N,) bool, still flying
    trails: np.ndarray  # (N, L, 2) float, m, each UAV's path over the last L - 1 steps
    obstacle_centers: np.ndarray  # (M, 2) float, m
    wind: np.ndarray  # (2,) float, m/s, during the step from here (the last frame: the last)
    outcome: str  # the run's outcome on its last step, "" before
    heights: np.ndarray | None = None  # (N,) float, m, a 3D run's z (None in 2D)
    targets: np.ndarray | None = None  # (A, 2) float, m, the points the flying UAVs fly to
    target_rows: np.ndarray | None = None  # (A,) int, their rows of result.target_points


def frame_data(result: RunResult, step: int, trail: int = TRAIL_STEPS) -> Frame:
    """The data of the frame showing `step` (0..result.steps) of `result`."""
    if not 0 <= step <= result.steps:
        raise ValueError(f"step: must be in 0..{result.steps}, got {step}")
    first = max(0, step - trail)
    wind = (result.wind[min(step, len(result.wind) - 1)] if len(result.wind)
            else np.zeros(2))
    pos = result.positions
    rows = result.assignment[step][result.assignment[step] >= 0]
    return Frame(step=step, time=step * result.tau, positions=pos[step, :, :2],
                 active=result.active[step],
                 trails=pos[first:step + 1, :, :2].transpose(1, 0, 2),
                 obstacle_centers=result.obstacle_centers[step, :, :2],
                 wind=np.asarray(wind)[:2],
                 outcome=result.outcome if step == result.steps else "",
                 heights=lift.heights(pos[step]),  # drawn as colour (None: a planar run)
                 targets=np.asarray(result.target_points)[rows, :2], target_rows=rows)


def ffmpeg_executable() -> str | None:
    """imageio-ffmpeg's bundled ffmpeg (the `animate` extra), else one on PATH, else None."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return shutil.which("ffmpeg")
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:  # the package without its binary
        return shutil.which("ffmpeg")


def outcome_text(result: RunResult) -> str:
    """One or two lines for the last frame, e.g. "success at step 128 (25.6 s)"."""
    at = f"step {result.steps} ({result.steps * result.tau:.1f} s)"
    if result.outcome == "timeout":
        return f"timeout after {result.steps} steps ({result.steps * result.tau:.1f} s)"
    if result.outcome == "collision" and result.collision:
        return f"collision at {at}\n{result.collision}"
    return f"{result.outcome} at {at}"


class _Scene:
    """The figure's artists, made once; `update` moves them to one frame. With `lights`
    ((T+1, N, 3) uint8, `lights.sample_colors`) and `target_rgb` ((K·N, 3) float, NaN: no
    colour) the UAVs are filled by their light and the targets drawn in their colour."""

    def __init__(self, result: RunResult, lights: np.ndarray | None = None,
                 target_rgb: np.ndarray | None = None):
        import matplotlib as mpl

        self.result = result
        self.lights = None if lights is None else lights / 255.0
        self.target_rgb = None
        if target_rgb is not None:
            rgb = np.where(np.isnan(target_rgb), np.nan, target_rgb / 255.0)
            green = np.array(mpl.colors.to_rgb("tab:green"))
            self.target_rgb = np.where(np.isnan(rgb), green, rgb)
        with mpl.rc_context(_STYLE):  # fonts are fixed when the artists are made
            self._build(result)

    def _build(self, result: RunResult) -> None:
        import matplotlib as mpl

        (x0, x1), (y0, y1) = result.bounds[:2]
        n = result.positions.shape[1]
        # fixed margins, no layout engine: one draw a frame, and nothing moves between frames
        # the title and the outcome above the axes, the legend below: neither hides a target
        self.fig = Figure(figsize=(FIGURE_SIZE, FIGURE_SIZE), dpi=DPI)
        self.fig.subplots_adjust(left=0.14, right=0.97, bottom=0.17, top=0.86)
        ax = self.fig.add_subplot()
        self.colors = mpl.colormaps["viridis"](np.linspace(0.0, 0.9, n))
        self.dropped = np.array(mpl.colors.to_rgba("0.75"))
        first = frame_data(result, 0, 0)
        assert first.targets is not None  # frame_data always sets them
        self.targets = ax.scatter(first.targets[:, 0], first.targets[:, 1], marker="x", s=24,
                                  color="tab:green", zorder=3)
        static: list[Artist] = []
        self.trails = LineCollection([], colors=self.colors, linewidths=1.0, alpha=0.7,
                                     zorder=2)
        ax.add_collection(self.trails)
        self.uavs = ax.scatter(result.positions[0, :, 0], result.positions[0, :, 1], s=16,
                               c=self.colors, edgecolors="black", linewidths=0.3, zorder=4)
        self.height_colors = None  # 3D: the UAVs' fill is their height (z), from the top
        if first.heights is not None and self.lights is None:  # (a show's lights fill them)
            z0, z1 = result.bounds[2]
            self.fig.subplots_adjust(right=0.86)  # room for the colour bar's labels
            self.height_colors = mpl.cm.ScalarMappable(mpl.colors.Normalize(z0, z1),
                                                       mpl.colormaps[HEIGHT_COLORMAP])
            self.fig.colorbar(self.height_colors, ax=ax, fraction=0.04, pad=0.02,
                              label="UAV height z (m)")
        if result.cylinder_radii is not None:  # the buildings a (3D) record holds, lit or not
            assert result.cylinder_centers is not None
            for k, ((cx, cy), r) in enumerate(zip(result.cylinder_centers,
                                                  result.cylinder_radii, strict=True)):
                static.append(ax.add_patch(Circle((cx, cy), r, color="0.35", alpha=0.6,
                                                  zorder=1,
                                                  label="building" if k == 0 else None)))
                static.append(ax.add_patch(Circle((cx, cy), r + result.d_obs, fill=False,
                                                  ls="--", lw=0.6, color="0.4", zorder=1)))
        self.obstacles: list[Circle] = []
        self.rings: list[Circle] = []
        centers = result.obstacle_centers
        for k, r in enumerate(result.obstacle_radii):
            if np.any(centers[0, k] != centers[-1, k]):
                static += ax.plot(centers[:, k, 0], centers[:, k, 1], ls=":", color="0.4",
                                  lw=0.8, zorder=1)
            # matplotlib's stubs want a tuple for the centre; any (2,) point is one
            self.obstacles.append(cast(Circle, ax.add_patch(Circle(
                centers[0, k, :2],  # type: ignore[arg-type]
                r, color="0.5", alpha=0.6, zorder=1,
                label="obstacle" if k == 0 else None))))
            self.rings.append(cast(Circle, ax.add_patch(Circle(
                centers[0, k, :2],  # type: ignore[arg-type]
                r + result.d_obs, fill=False, ls="--", lw=0.6, color="0.4",
                zorder=1, label="clearance" if k == 0 else None))))
        # wind: an arrow centred in the upper left corner, longest at the run's strongest wind
        speeds = (np.linalg.norm(result.wind[:, :2], axis=1) if len(result.wind)
                  else np.zeros(1))  # the arrow shows the horizontal wind
        self.wind_max = float(speeds.max())
        self.wind_length = WIND_ARROW * min(x1 - x0, y1 - y0)  # m on the map
        self.wind_anchor = np.array([x0 + 0.1 * (x1 - x0), y1 - 0.1 * (y1 - y0)])
        self.wind_arrow = cast(FancyArrowPatch, ax.add_patch(FancyArrowPatch(
            self.wind_anchor, self.wind_anchor,  # type: ignore[arg-type]  # stubs: any point
            arrowstyle="-|>", mutation_scale=10, color="tab:blue", lw=1.2, zorder=5,
            visible=False)))
        self.wind_label = ax.text(x0 + 0.02 * (x1 - x0),
                                  self.wind_anchor[1] - 0.6 * self.wind_length, "",
                                  ha="left", va="top", color="tab:blue", zorder=5)
        self.clock = ax.text(0.02, 0.02, "", transform=ax.transAxes, ha="left", va="bottom")
        self.outcome = self.fig.text(
            0.5, 0.935, outcome_text(result), ha="center", va="top", fontsize=8,
            weight="bold", zorder=6, visible=False,
            color=OUTCOME_COLORS.get(result.outcome, "0.3"))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        title = self.fig.text(0.5, 0.985, f"{result.scenario}, {result.planner}, seed "
                              f"{result.seed}", ha="center", va="top",
                              fontsize=_STYLE["axes.titlesize"])
        handles: list[Artist] = [Line2D([], [], ls="", marker="x", color="tab:green",
                                        label="target (this leg)"),
                   Line2D([], [], ls="", marker="o", mfc=self.colors[0], mec="black",
                          mew=0.3, label="UAV")]
        handles += [h for h in ax.get_legend_handles_labels()[0]]
        legend = ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1),
                           ncol=min(4, len(handles)), frameon=False)
        self._paste_static_layer([*static, title, legend])

    def _paste_static_layer(self, static: list) -> None:
        """Render what never changes (axes, ticks, labels, legend, targets) once, hide it,
        and paste that image under every frame: a frame then renders only what moves."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        moving = [self.trails, self.uavs, self.targets, *self.obstacles, *self.rings,
                  self.wind_arrow, self.wind_label, self.clock, self.outcome]
        shown = [a.get_visible() for a in moving]
        for artist in moving:
            artist.set_visible(False)
        canvas = FigureCanvasAgg(self.fig)
        canvas.draw()
        background = np.asarray(canvas.buffer_rgba()).copy()  # (H, W, 4) uint8, top row first
        for artist, visible in zip(moving, shown, strict=True):
            artist.set_visible(visible)
        for artist in static:
            artist.set_visible(False)
        ax = self.fig.axes[0]
        ax.set_axis_off()
        for other in self.fig.axes[1:]:  # a 3D run's colour bar is in the image too
            other.set_visible(False)
        self.fig.patch.set_visible(False)
        self.fig.figimage(background, zorder=-1, origin="upper")

    def update(self, frame: Frame) -> None:
        self.uavs.set_offsets(frame.positions)
        assert frame.targets is not None  # frame_data always sets them
        self.targets.set_offsets(frame.targets)
        if self.target_rgb is not None:
            # matplotlib's stubs leave out (K, 4) arrays of colours, which it takes
            self.targets.set_color(self.target_rgb[frame.target_rows])  # type: ignore[arg-type]
        if self.lights is not None:
            fill = np.column_stack([self.lights[frame.step], np.ones(len(frame.positions))])
        elif frame.heights is None:
            fill = self.colors
        else:
            assert self.height_colors is not None  # 3D without lights
            fill = self.height_colors.to_rgba(frame.heights)
        # the stubs leave out arrays of colours and (N, L, 2) arrays of segments
        self.uavs.set_facecolor(
            np.where(frame.active[:, None], fill, self.dropped))  # type: ignore[arg-type]
        self.trails.set_segments(frame.trails)  # type: ignore[arg-type]
        for center, obstacle, ring in zip(frame.obstacle_centers, self.obstacles, self.rings,
                                          strict=True):
            obstacle.set_center(center)
            ring.set_center(center)
        speed = float(np.linalg.norm(frame.wind))
        self.wind_arrow.set_visible(speed > 0.0)
        self.wind_label.set_visible(speed > 0.0)
        if speed > 0.0:
            half = 0.5 * self.wind_length * frame.wind / self.wind_max
            self.wind_arrow.set_positions(self.wind_anchor - half, self.wind_anchor + half)
            self.wind_label.set_text(f"wind {speed:.2f} m/s")
        self.clock.set_text(f"step {frame.step}/{self.result.steps}   t = {frame.time:.1f} s")
        self.outcome.set_visible(bool(frame.outcome))


def animate(result: RunResult, out_dir: str | Path, *, formats: Sequence[str] = FORMATS,
            max_frames: int = DEFAULT_MAX_FRAMES, fps: float = DEFAULT_FPS,
            colors: np.ndarray | None = None) -> list[Path]:
    """Write `out_dir/animation.gif` and, where ffmpeg is found, `out_dir/animation.mp4`.

    Each frame shows, after one step, the UAVs with their last `TRAIL_STEPS` steps of path
    (dropped-out UAVs in grey), the targets of the leg being flown (those the flying UAVs
    are assigned to), the obstacles where they are (a moving one's
    whole path dotted) with their clearance ring (radius + d_obs), the wind as an arrow in
    the upper left corner when it blows (longest at the run's strongest wind), the step and
    the time (step * tau), and on the last frame the outcome above the axes, held for
    `HOLD_SECONDS`. With `colors` (the target points' colours, (K·N, 3) float, NaN: none;
    `lights.target_colors`) each UAV is filled by its light and each target drawn in its
    colour.
    A 3D run is seen from the top: each UAV filled by its height z (a colour bar over the
    workspace's z range), spheres as discs and buildings as discs with their clearance
    ring, the horizontal wind as the arrow.
    Frames: `frame_steps(result.steps, max_frames)`: every step up to `max_frames - 1` steps,
    else `max_frames` evenly spaced steps including the first and the last.
    Each file is rendered to a temporary file beside it and then renamed over it.
    Returns the files written; an mp4 without ffmpeg is skipped with a logged warning.
    """
    import matplotlib as mpl
    from matplotlib.animation import FFMpegWriter, PillowWriter

    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ValueError(f"formats: unknown format {unknown[0]!r} (choose from "
                         f"{', '.join(FORMATS)})")
    if not fps > 0:
        raise ValueError(f"fps: must be > 0, got {fps}")
    steps = frame_steps(result.steps, max_frames)
    ffmpeg = ffmpeg_executable() if "mp4" in formats else None
    if "mp4" in formats and ffmpeg is None:
        _log.warning("animation.mp4 skipped: no ffmpeg found (pip install 'eospp[animate]' "
                     "or put ffmpeg on PATH)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    writers: dict[Path, AbstractMovieWriter] = {}
    # matplotlib's stubs say fps: int; the writers take any positive frame rate
    if "gif" in formats:
        writers[out_dir / "animation.gif"] = PillowWriter(fps=fps)  # type: ignore[arg-type]
    if "mp4" in formats and ffmpeg is not None:
        writers[out_dir / "animation.mp4"] = FFMpegWriter(fps=fps)  # type: ignore[arg-type]
    rc: dict[RcKeyType, Any] = {"animation.ffmpeg_path": ffmpeg or "ffmpeg"}
    temporaries: dict[Path, Path] = {}
    try:
        with mpl.rc_context(rc), contextlib.ExitStack() as stack:
            lights = None
            if colors is not None and np.isfinite(colors).any():
                lights = sample_colors(light_keys(result, colors), len(result.positions))
            scene = _Scene(result, lights, None if lights is None else colors)
            for path, writer in writers.items():
                fd, name = tempfile.mkstemp(dir=out_dir, prefix=f".{path.name}.",
                                            suffix=path.suffix)
                os.close(fd)
                temporaries[path] = Path(name)
                stack.enter_context(writer.saving(scene.fig, name, DPI))
            for step in steps:
                scene.update(frame_data(result, int(step)))
                for writer in writers.values():
                    writer.grab_frame()
            # the GIF writer (Pillow) merges these identical frames into one long frame
            for _ in range(round(HOLD_SECONDS * fps)):
                for writer in writers.values():
                    writer.grab_frame()
        for path, tmp in temporaries.items():
            publish(tmp, path)
    finally:
        for tmp in temporaries.values():
            tmp.unlink(missing_ok=True)
    return list(writers)
