"""The environments' frames: the current step drawn from above (x, y), fast enough to
record every step of an episode.

`rgb_array` returns the current frame, (H, W, 3) uint8 (350 × 350); `human` draws it in a
matplotlib window as the episode runs (under a non-interactive backend such as
`MPLBACKEND=Agg` nothing is shown and nothing fails). The still parts (bounds, fixed
obstacles with their clearance ring, cylinders' footprints, target points) are drawn once
per episode; a frame redraws only the UAVs, the moving obstacles and the step counter
(matplotlib blitting). A 3D world is seen from above, each UAV coloured by its height.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

import numpy as np

from eospp.geometry.lift import heights
from eospp.world.loop import World

FRAME_INCHES = 3.5  # a square figure
FRAME_DPI = 100  # 350 x 350 pixels


class RenderMode(StrEnum):
    RGB_ARRAY = "rgb_array"  # render() returns the current frame
    HUMAN = "human"  # every reset and step draws the frame in a matplotlib window


def render_mode_of(value: str | None) -> RenderMode | None:
    """The render mode `value` names (None: no rendering); ValueError otherwise."""
    if value is None:
        return None
    try:
        return RenderMode(value)
    except ValueError:
        raise ValueError(f"render_mode: must be None, 'rgb_array' or 'human', got "
                         f"{value!r}") from None


class FrameRenderer:
    """Draws a `World`'s current step; one per environment, its figure kept across steps
    (the still background redrawn once per world)."""

    def __init__(self, mode: RenderMode, fps: float) -> None:
        self.mode = mode
        self.fps = fps  # frames per second of the human window: 1 / τ
        self._figure: Any = None
        self._world: World | None = None
        self._background: Any = None

    def frame(self, world: World) -> np.ndarray:
        """(H, W, 3) uint8: the world's current step."""
        canvas = self._draw(world)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def show(self, world: World) -> None:
        """Draw the world's current step in the window (human mode)."""
        canvas = self._draw(world)
        if self._interactive():
            canvas.blit(self._figure.bbox)
            canvas.flush_events()
            canvas.start_event_loop(1.0 / self.fps)

    def close(self) -> None:
        if self._figure is not None and self.mode == RenderMode.HUMAN:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
        self._figure = self._world = self._background = None

    def _interactive(self) -> bool:
        from matplotlib import get_backend
        from matplotlib.backends import BackendFilter, backend_registry

        return get_backend().lower() in backend_registry.list_builtin(BackendFilter.INTERACTIVE)

    def _draw(self, world: World) -> Any:
        """The canvas with the world's current step drawn on it."""
        if self._figure is None:
            self._open()
        if world is not self._world:
            self._set_world(world)
        canvas = self._figure.canvas
        canvas.restore_region(self._background)
        pos = world.positions
        self._uavs.set_offsets(pos[:, :2])
        colours = np.where(world.active[:, None], self._colours(world), (0.6, 0.6, 0.6, 1.0))
        self._uavs.set_facecolors(colours)
        centers = world.instance.obstacles_at(world.step_index)
        for patch, ring, k in self._moving:
            x, y = (float(v) for v in centers[k, :2])
            patch.set_center((x, y))
            ring.set_center((x, y))
        outcome = "" if world.outcome is None else f", {world.outcome}"
        self._label.set_text(f"step {world.step_index}{outcome}")
        ax = self._axes
        for artist in (*[a for p in self._moving for a in p[:2]], self._uavs, self._label):
            ax.draw_artist(artist)
        return canvas

    def _colours(self, world: World) -> np.ndarray:
        """(N, 4) RGBA: one colour per UAV (2D), or its height on the colour map (3D)."""
        import matplotlib as mpl

        cmap = mpl.colormaps["viridis"]
        z = heights(world.positions)
        if z is None:  # planar: no height to colour by
            return cmap(np.linspace(0.0, 0.9, len(world.positions)))
        (z0, z1) = world.instance.scenario.bounds[2]
        return cmap(np.clip((z - z0) / (z1 - z0), 0.0, 1.0))

    def _open(self) -> None:
        if self.mode == RenderMode.HUMAN:
            import matplotlib.pyplot as plt

            self._figure = plt.figure(figsize=(FRAME_INCHES, FRAME_INCHES), dpi=FRAME_DPI)
            if self._interactive():
                plt.show(block=False)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._figure = Figure(figsize=(FRAME_INCHES, FRAME_INCHES), dpi=FRAME_DPI)
            FigureCanvasAgg(self._figure)

    def _set_world(self, world: World) -> None:
        """Draw the still background of a new world and keep its pixels."""
        from matplotlib.patches import Circle

        fig = self._figure
        fig.clear()
        ax = fig.add_axes((0.12, 0.1, 0.84, 0.84))
        instance = world.instance
        sc = instance.scenario
        lim = sc.limits
        (x0, x1), (y0, y1) = sc.bounds[0], sc.bounds[1]
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        moving = np.any(instance.obstacle_velocities != 0.0, axis=1)
        centers = instance.obstacles_at(world.step_index)
        self._moving = []
        for k, r in enumerate(instance.obstacle_radii):
            xy = (float(centers[k, 0]), float(centers[k, 1]))
            patch = Circle(xy, r, color="0.5", alpha=0.6, animated=bool(moving[k]))
            ring = Circle(xy, r + lim.d_obs, fill=False, ls="--", lw=0.6,
                          color="0.4", animated=bool(moving[k]))
            ax.add_patch(patch)
            ax.add_patch(ring)
            if moving[k]:
                self._moving.append((patch, ring, k))
        for c, r in zip(instance.cylinder_centers, instance.cylinder_radii, strict=True):
            ax.add_patch(Circle((float(c[0]), float(c[1])), r, color="0.35", alpha=0.7))
        targets = instance.targets
        ax.scatter(targets[:, 0], targets[:, 1], marker="x", s=14, color="tab:green",
                   linewidths=0.8)
        radius_pts = 0.5 * lim.d_uav * 72.0 * FRAME_INCHES * 0.84 / max(x1 - x0, y1 - y0)
        self._uavs = ax.scatter(world.positions[:, 0], world.positions[:, 1],
                                s=max(4.0, (2.0 * radius_pts) ** 2), edgecolors="black",
                                linewidths=0.3, animated=True, zorder=3)
        self._label = ax.text(0.02, 0.97, "", transform=ax.transAxes, fontsize=7,
                              va="top", animated=True)
        self._axes = ax
        fig.canvas.draw()
        self._background = fig.canvas.copy_from_bbox(fig.bbox)
        self._world = world
