"""Figures in the style of the paper: trajectories (Figs. 5-8) and anytime curves (Figs. 3-4).

Plot functions take results and return a matplotlib Figure; saving is `storage.save_figure`.
They never call `pyplot.show`, so they work headless (MPLBACKEND=Agg).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from eospp.world.record import RunResult

if TYPE_CHECKING:
    from matplotlib.typing import LegendLocType, RcKeyType

COLUMN_WIDTH = 3.5  # inches, one column of a two-column paper
PLANNER_COLORS = {"eospp": "tab:blue", "baseline": "tab:red"}
_STYLE: dict[RcKeyType, Any] = {"font.size": 8, "axes.titlesize": 9, "axes.labelsize": 8,
                                "legend.fontsize": 7}


def _figure(width: float = COLUMN_WIDTH, height: float = COLUMN_WIDTH) -> Figure:
    import matplotlib as mpl

    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(width, height), dpi=200, layout="constrained")
        fig.add_subplot()
    return fig


def planner_color(name: str) -> str:
    return PLANNER_COLORS.get(name, "tab:green")


def plot_trajectory(result: RunResult, title: str | None = None, snapshots: int = 4) -> Figure:
    """Start grid, targets, obstacles with their clearance ring, each UAV's executed path,
    the swarm at a few representative steps, and the collision if there was one. The title
    is wrapped to the figure's width and the legend sits below the axes, so neither is cut
    nor hides a target. A 3D run's is `plot_trajectory_3d`."""
    import matplotlib as mpl

    if result.dimension == 3:  # another drawing: a 3D view and top and side projections
        return plot_trajectory_3d(result, title, snapshots)
    fig = _figure(COLUMN_WIDTH, COLUMN_WIDTH * 1.3)
    ax = fig.axes[0]
    with mpl.rc_context(_STYLE):
        pos = result.positions
        (x0, x1), (y0, y1) = result.bounds
        colors = mpl.colormaps["viridis"](np.linspace(0.0, 0.9, pos.shape[1]))
        for i in range(pos.shape[1]):
            ax.plot(pos[:, i, 0], pos[:, i, 1], color=colors[i], lw=0.8, zorder=2)
        if result.steps > 1 and snapshots > 0:
            shown = np.unique(np.linspace(0, result.steps, snapshots + 2)[1:-1].astype(int))
            ax.scatter(pos[shown, :, 0].ravel(), pos[shown, :, 1].ravel(), s=5, color="0.3",
                       zorder=3, linewidths=0,
                       label="swarm at t = " + ", ".join(str(t) for t in shown))
        ax.scatter(pos[0, :, 0], pos[0, :, 1], marker="s", s=12, color="black",
                   label="start", zorder=4)
        legs = len(np.unique(result.legs())) if result.steps else 1
        ax.scatter(result.target_points[:, 0], result.target_points[:, 1], marker="x", s=24,
                   color="tab:green", label="target" if legs == 1 else
                   f"targets of the {legs} legs", zorder=4)
        centers = result.obstacle_centers
        for k, r in enumerate(result.obstacle_radii):
            c_end = centers[-1, k]
            ax.add_patch(Circle(c_end, r, color="0.5", alpha=0.6, zorder=1,
                                label="obstacle" if k == 0 else None))
            ax.add_patch(Circle(c_end, r + result.d_obs, fill=False, ls="--", lw=0.6,
                                color="0.4", zorder=1, label="clearance" if k == 0 else None))
            if np.any(centers[0, k] != c_end):
                ax.plot(centers[:, k, 0], centers[:, k, 1], ls=":", color="0.4", lw=0.8)
        if result.outcome == "collision":
            ax.scatter(pos[-1, :, 0], pos[-1, :, 1], marker="o", s=10, color="tab:red",
                       zorder=5)
            ax.plot([], [], "o", color="tab:red", ms=3, label="at collision")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(_wrapped(title or f"{result.scenario}, {result.planner}:\n"
                              f"{result.outcome} after {result.steps} steps"))
        fig.legend(loc="outside lower center", ncol=2, frameon=False)
    return fig


def _wrapped(title: str, width: int = 38) -> str:
    """A title's lines broken at `width` characters (a longer word is kept whole)."""
    import textwrap

    return "\n".join(part for line in title.splitlines()
                     for part in textwrap.wrap(line, width, break_long_words=False) or [""])


def plot_trajectory_3d(result: RunResult, title: str | None = None, snapshots: int = 4
                       ) -> Figure:
    """A 3D run in the style of `plot_trajectory`: a 3D view, the top (x-y) and the side
    (x-z) projections of each UAV's path, the swarm at a few steps, start and target points,
    sphere obstacles with their clearance and, when the result carries them
    (`cylinder_centers` (C, 2), `cylinder_radii` (C,), `cylinder_z` (C, 2), m), the vertical
    cylinders. result.positions: (T+1, N, 3) float, m; bounds (3, 2)."""
    import matplotlib as mpl

    pos = np.asarray(result.positions, dtype=float)
    if pos.ndim != 3 or pos.shape[2] != 3:
        raise ValueError(f"plot_trajectory_3d: positions must have shape (T+1, N, 3), got "
                         f"{pos.shape}")
    bounds = np.asarray(result.bounds, dtype=float)
    def cylinders(name: str, shape: tuple[int, ...]) -> np.ndarray:  # None: no cylinders
        value = getattr(result, name, None)
        return np.zeros(shape) if value is None else np.asarray(value, dtype=float)

    cyl_centers = cylinders("cylinder_centers", (0, 2))
    cyl_radii = cylinders("cylinder_radii", (0,))
    cyl_z = cylinders("cylinder_z", (0, 2))
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(2 * COLUMN_WIDTH, 1.1 * COLUMN_WIDTH), dpi=200,
                     layout="constrained")
        grid = fig.add_gridspec(2, 2, width_ratios=(1.4, 1.0))
        view = fig.add_subplot(grid[:, 0], projection="3d")
        top = fig.add_subplot(grid[0, 1])
        side = fig.add_subplot(grid[1, 1])
        colors = mpl.colormaps["viridis"](np.linspace(0.0, 0.9, pos.shape[1]))
        shown = np.zeros(0, dtype=int)
        if result.steps > 1 and snapshots > 0:
            shown = np.unique(np.linspace(0, result.steps, snapshots + 2)[1:-1].astype(int))
        snap_label = "swarm at t = " + ", ".join(str(t) for t in shown)
        # the 3D view
        for i in range(pos.shape[1]):
            view.plot(pos[:, i, 0], pos[:, i, 1], pos[:, i, 2], color=colors[i], lw=0.7)
        if len(shown):
            snap = pos[shown].reshape(-1, 3)
            view.scatter(snap[:, 0], snap[:, 1], snap[:, 2], s=3, color="0.3", linewidths=0)
        view.scatter(*pos[0].T, marker="s", s=8, color="black")
        view.scatter(*np.asarray(result.target_points, float).T, marker="x", s=14,
                     color="tab:green")
        u, v = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 24), np.linspace(0.0, np.pi, 12))
        centers = np.asarray(result.obstacle_centers, dtype=float)
        for k, r in enumerate(result.obstacle_radii):
            c = centers[-1, k]
            view.plot_surface(c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
                              c[2] + r * np.cos(v), color="0.5", alpha=0.35, linewidth=0)
        theta, height = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 32), np.linspace(0.0, 1.0, 2))
        for (cx, cy), r, (z0, z1) in zip(cyl_centers, cyl_radii, cyl_z, strict=True):
            view.plot_surface(cx + r * np.cos(theta), cy + r * np.sin(theta),
                              z0 + (z1 - z0) * height, color="0.45", alpha=0.35, linewidth=0)
        view.set_xlim(*bounds[0])
        view.set_ylim(*bounds[1])
        view.set_zlim(*bounds[2])
        view.set_box_aspect(tuple(bounds[:, 1] - bounds[:, 0]), zoom=0.85)
        view.set_xlabel("x (m)")
        view.set_ylabel("y (m)")
        view.set_zlabel("z (m)")
        # the projections: top (x, y) and side (x, z)
        for ax, (a, b), name in ((top, (0, 1), "y"), (side, (0, 2), "z")):
            for i in range(pos.shape[1]):
                ax.plot(pos[:, i, a], pos[:, i, b], color=colors[i], lw=0.7, zorder=2)
            if len(shown):
                ax.scatter(pos[shown, :, a].ravel(), pos[shown, :, b].ravel(), s=4,
                           color="0.3", zorder=3, linewidths=0, label=snap_label)
            ax.scatter(pos[0, :, a], pos[0, :, b], marker="s", s=10, color="black",
                       label="start", zorder=4)
            ax.scatter(result.target_points[:, a], result.target_points[:, b], marker="x",
                       s=20, color="tab:green", label="target", zorder=4)
            for k, r in enumerate(result.obstacle_radii):  # a sphere projects to a disc
                c = centers[-1, k]
                ax.add_patch(Circle((c[a], c[b]), r, color="0.5", alpha=0.6, zorder=1,
                                    label="obstacle" if k == 0 else None))
                ax.add_patch(Circle((c[a], c[b]), r + result.d_obs, fill=False, ls="--",
                                    lw=0.6, color="0.4", zorder=1,
                                    label="clearance" if k == 0 else None))
                if np.any(centers[0, k] != c):
                    ax.plot(centers[:, k, a], centers[:, k, b], ls=":", color="0.4", lw=0.8)
            for k, ((cx, cy), r, (z0, z1)) in enumerate(zip(cyl_centers, cyl_radii, cyl_z,
                                                            strict=True)):
                label = "building" if k == 0 else None
                if b == 1:
                    ax.add_patch(Circle((cx, cy), r, color="0.45", alpha=0.6, zorder=1,
                                        label=label))
                else:
                    ax.add_patch(Rectangle((cx - r, z0), 2.0 * r, z1 - z0, color="0.45",
                                           alpha=0.6, zorder=1, label=label))
            if result.outcome == "collision":
                ax.scatter(pos[-1, :, a], pos[-1, :, b], marker="o", s=8, color="tab:red",
                           zorder=5)
                ax.plot([], [], "o", color="tab:red", ms=3, label="at collision")
            ax.set_xlim(*bounds[a])
            ax.set_ylim(*bounds[b])
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel(f"{name} (m)")
        top.set_title("top view", fontsize=_STYLE["axes.labelsize"])
        side.set_title("side view", fontsize=_STYLE["axes.labelsize"])
        top.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=True, framealpha=0.8)
        fig.suptitle(title or f"{result.scenario}, {result.planner}: {result.outcome} "
                     f"after {result.steps} steps", fontsize=_STYLE["axes.titlesize"])
    return fig


def plot_anytime(curves: Mapping[str, Sequence[np.ndarray]], title: str = "",
                 onsets: Sequence[int] = (), band: str = "iqr", onset_ticks: bool = False,
                 legend_loc: LegendLocType = "upper right") -> Figure:
    """Sum of distances to the assigned targets per step (paper Figs. 3-4).

    curves: planner name -> one (T_k,) array per run; runs end at different steps, so each
    step's statistic is over the runs still flying. One run gives a line; several give
    the median with an interquartile band (`band="iqr"`) or the mean ± std (`"std"`).
    onsets: wind onset steps, drawn as a dashed line (one run) or a shaded range;
    `onset_ticks` adds a tick on the time axis at each distinct onset.
    """
    import matplotlib as mpl

    fig = _figure(COLUMN_WIDTH, COLUMN_WIDTH * 0.7)
    ax = fig.axes[0]
    with mpl.rc_context(_STYLE):
        for name, runs in curves.items():
            runs = [np.asarray(r, dtype=float) for r in runs if len(r)]
            if not runs:
                continue
            color = planner_color(name)
            length = max(len(r) for r in runs)
            table = np.full((len(runs), length), np.nan)
            for k, r in enumerate(runs):
                table[k, : len(r)] = r
            steps = np.arange(1, length + 1)
            if len(runs) == 1:
                ax.plot(steps, table[0], color=color, lw=1.0, label=name)
                continue
            if band == "std":
                mid = np.nanmean(table, axis=0)
                sd = np.nanstd(table, axis=0)
                lo, hi, label = mid - sd, mid + sd, f"{name} (mean ± std, {len(runs)} runs)"
            else:
                lo, mid, hi = np.nanpercentile(table, [25, 50, 75], axis=0)
                label = f"{name} (median, IQR, {len(runs)} runs)"
            ax.plot(steps, mid, color=color, lw=1.0, label=label)
            ax.fill_between(steps, lo, hi, color=color, alpha=0.25, linewidth=0)
        onsets = [o for o in onsets if o is not None]
        if len(set(onsets)) == 1:
            ax.axvline(onsets[0], ls="--", color="0.3", lw=0.8, label="wind onset")
        elif onsets:
            ax.axvspan(min(onsets), max(onsets), color="0.85", zorder=0,
                       label=f"wind onsets ({min(onsets)}-{max(onsets)})")
            if onset_ticks:
                ticks = sorted(set(onsets))
                ax.plot(ticks, np.zeros(len(ticks)), "|", color="0.2", ms=5, clip_on=False,
                        zorder=5, label="onset of a run")
        ax.set_xlabel("time step")
        ax.set_ylabel("sum of distances to targets (m)")
        ax.set_ylim(bottom=0)
        if title:
            ax.set_title(title)
        ax.legend(loc=legend_loc)
    return fig


def plot_safety(report: Mapping, title: str = "") -> Figure:
    """The show safety report as one page (`eospp.results.safety_report.safety_report`): over time,
    the least distance between two drones over each step's flown segments, the largest
    horizontal and vertical speeds, and the largest acceleration, each with its limit
    (dashed) and its extreme marked; each panel's title gives the extreme with its time and
    UAVs, the page's the verdict; the legends sit right of the axes."""
    import matplotlib as mpl

    s, checks, limits = report["series"], report["checks"], report["limits"]
    t = np.asarray(s["t"], dtype=float)

    def headline(key: str, label: str, cmp: str) -> str:
        c = checks[key]
        if c["value"] is None or c["t"] is None:
            return f"{label}: none"
        who = c.get("uavs", c.get("uav"))
        who = ", ".join(map(str, who)) if isinstance(who, list) else who
        verdict = "ok" if c["ok"] else f"BREAKS the limit ({c['violations']} times)"
        return (f"{label} {c['value']:.3f} {c['unit']} at t = {c['t']:.2f} s (UAV {who}); "
                f"limit {cmp} {c['limit']:g} {c['unit']}: {verdict}")

    def mark(ax, key: str, color: str, marker: str) -> None:
        c = checks[key]
        if c["value"] is not None and c["t"] is not None:
            ax.plot([c["t"]], [c["value"]], marker, color=color, ms=6, zorder=5)

    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(8.3, 8.0), dpi=150, layout="constrained")
        axes = fig.subplots(3, 1, sharex=True)
        verdict = "PASS" if report["ok"] else "FAIL"
        fig.suptitle(_wrapped(f"Show safety: {verdict}" + (f" — {title}" if title else ""),
                              100), color="tab:green" if report["ok"] else "tab:red")
        ax = axes[0]
        if s["min_distance_over_step"]:
            ax.step(t[:-1], s["min_distance_over_step"], where="post", lw=0.8,
                    color="tab:blue", label="least distance over\neach step (continuous)")
            ax.plot(t, s["min_distance"], ".", ms=1.5, color="0.4", label="at the samples")
        ax.axhline(limits["min_distance"], ls="--", color="tab:red", lw=0.8,
                   label=f"limit {limits['min_distance']:g} m")
        mark(ax, "min_distance", "tab:red", "v")
        ax.set_title(headline("min_distance", "minimum distance", "≥"), fontsize=7, loc="left")
        ax.set_ylabel("min distance (m)")
        ax = axes[1]
        for key, color, label in (("max_horizontal_speed", "tab:blue", "horizontal"),
                                  ("max_vertical_speed", "tab:orange", "vertical")):
            if s[key]:
                ax.step(t[:-1], s[key], where="post", lw=0.8, color=color,
                        label=f"largest {label} speed")
            ax.axhline(limits[key], ls="--", color=color, lw=0.8,
                       label=f"{label} limit {limits[key]:g} m/s")
            mark(ax, key, color, "^")
        ax.set_title(headline("max_horizontal_speed", "horizontal speed", "≤") + "\n" +
                     headline("max_vertical_speed", "vertical speed", "≤"), fontsize=7,
                     loc="left")
        ax.set_ylabel("speed (m/s)")
        ax = axes[2]
        if s["max_acceleration"]:
            ax.plot(t, s["max_acceleration"], lw=0.8, color="tab:purple",
                    label="largest acceleration\n|Δv|/τ")
        ax.axhline(limits["max_acceleration"], ls="--", color="tab:purple", lw=0.8,
                   label=f"limit {limits['max_acceleration']:g} m/s²")
        mark(ax, "max_acceleration", "tab:purple", "^")
        ax.set_title(headline("max_acceleration", "acceleration", "≤"), fontsize=7, loc="left")
        ax.set_ylabel("acceleration (m/s²)")
        ax.set_xlabel(f"time (s), steps of τ = {float(report['tau']):g} s")
        for ax in axes:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=6,
                      frameon=False)
    return fig
