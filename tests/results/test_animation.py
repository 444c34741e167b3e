"""Animations of one run: the frames chosen, what each frame draws, the files written."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest
from PIL import Image, ImageChops

import eospp
from eospp.results import animation
from eospp.results.animation import _Scene, animate, frame_data, frame_steps

# Two UAVs crossing the workspace while an obstacle drifts across their paths.
MOVING_OBSTACLE = """
name = "moving-obstacle"
[swarm]
start = { kind = "points", points = [[10.0, 30.0], [10.0, 20.0]] }
target = { kind = "points", points = [[40.0, 30.0], [40.0, 20.0]] }
[run]
max_steps = 12
[[obstacles]]
center = [25.0, 45.0]
radius = 2.0
velocity = [0.0, -1.0]
"""


FPS = 4.0  # frames/s in these tests: a short hold at the end, so fewer frames to render


def _short(scenario: eospp.Scenario, steps: int) -> eospp.Scenario:
    return dataclasses.replace(scenario, run=dataclasses.replace(scenario.run, max_steps=steps))


@pytest.fixture(scope="module")
def result() -> eospp.RunResult:
    """obstacle-blocking, seed 1, cut at 30 steps (a timeout well before the targets)."""
    scenario = _short(eospp.builtin_scenario("obstacle-blocking"), 30)
    return eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=5))


@pytest.fixture(scope="module")
def moving() -> eospp.RunResult:
    scenario = eospp.parse_scenario(MOVING_OBSTACLE)
    return eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=3))


@pytest.fixture(scope="module")
def gif(result: eospp.RunResult, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("run")
    return out, animate(result, out, formats=("gif",), fps=FPS)


def _frames(path) -> list[Image.Image]:
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(im.convert("RGB"))
            frames[-1].info["duration"] = im.info["duration"]
        return frames


def test_frame_steps_shows_every_step_when_they_fit():
    assert frame_steps(30, 150).tolist() == list(range(31))
    assert frame_steps(0, 150).tolist() == [0]
    assert frame_steps(4, 5).tolist() == [0, 1, 2, 3, 4]


def test_frame_steps_subsamples_evenly_keeping_first_and_last():
    assert frame_steps(10, 4).tolist() == [0, 3, 6, 10]
    for steps, max_frames in [(500, 150), (151, 150), (1000, 2), (37, 7)]:
        shown = frame_steps(steps, max_frames)
        assert len(shown) == max_frames
        assert shown[0] == 0 and shown[-1] == steps
        assert np.all(np.diff(shown) >= 1)
        assert np.diff(shown).max() - np.diff(shown).min() <= 1  # evenly spaced


def test_frame_steps_rejects_fewer_than_two_frames():
    with pytest.raises(ValueError, match="max_frames"):
        frame_steps(10, 1)


def test_gif_has_one_frame_per_step_and_the_swarm_moves(gif, result):
    out, paths = gif
    assert paths == [out / "animation.gif"]
    assert paths[0].stat().st_size > 0
    frames = _frames(paths[0])
    assert len(frames) == result.steps + 1 == 31
    assert ImageChops.difference(frames[0], frames[-1]).getbbox() is not None
    assert ImageChops.difference(frames[1], frames[2]).getbbox() is not None


def test_gif_holds_the_last_frame(gif):
    frames = _frames(gif[1][0])
    per_frame = frames[0].info["duration"]
    assert per_frame == 1000 / FPS
    hold = round(animation.HOLD_SECONDS * FPS)
    assert frames[-1].info["duration"] == per_frame * (1 + hold)


def test_animate_leaves_no_temporary_files(gif):
    out, _ = gif
    assert sorted(p.name for p in out.iterdir()) == ["animation.gif"]


def test_a_long_run_is_subsampled_to_max_frames(result, tmp_path):
    (path,) = animate(result, tmp_path, formats=("gif",), max_frames=5, fps=FPS)
    assert len(_frames(path)) == 5


def test_a_moving_obstacle_is_drawn_where_it_is(moving):
    first, last = frame_data(moving, 0), frame_data(moving, moving.steps)
    assert moving.steps > 5
    np.testing.assert_allclose(first.obstacle_centers, [[25.0, 45.0]])
    np.testing.assert_allclose(last.obstacle_centers,
                               [[25.0, 45.0 - moving.steps * moving.tau]])
    scene = _Scene(moving)
    scene.update(last)
    np.testing.assert_allclose(scene.obstacles[0].center, last.obstacle_centers[0])
    np.testing.assert_allclose(scene.rings[0].center, last.obstacle_centers[0])
    assert scene.rings[0].radius == pytest.approx(2.0 + moving.d_obs)


def test_frame_data_trails_are_the_last_steps_of_path(result):
    frame = frame_data(result, 20, trail=5)
    assert frame.trails.shape == (9, 6, 2)
    np.testing.assert_array_equal(frame.trails[:, -1], result.positions[20])
    np.testing.assert_array_equal(frame.trails[:, 0], result.positions[15])
    assert frame_data(result, 2, trail=5).trails.shape == (9, 3, 2)
    assert frame.time == pytest.approx(20 * result.tau)


def test_the_wind_arrow_shows_only_while_the_wind_blows(result):
    wind = np.zeros_like(result.wind)
    wind[10:] = (0.3, 0.4)
    windy = dataclasses.replace(result, wind=wind)
    scene = _Scene(windy)
    scene.update(frame_data(windy, 5))
    assert not scene.wind_arrow.get_visible()
    scene.update(frame_data(windy, 20))
    assert scene.wind_arrow.get_visible()
    assert scene.wind_label.get_text() == "wind 0.50 m/s"


def test_the_outcome_shows_on_the_last_frame_only(result):
    scene = _Scene(result)
    scene.update(frame_data(result, result.steps - 1))
    assert not scene.outcome.get_visible()
    scene.update(frame_data(result, result.steps))
    assert scene.outcome.get_visible()
    assert scene.outcome.get_text() == "timeout after 30 steps (6.0 s)"


def test_mp4_is_written_with_the_animate_extra(result, tmp_path):
    pytest.importorskip("imageio_ffmpeg",
                        reason="mp4 needs ffmpeg: pip install 'eospp[animate]' (imageio-ffmpeg)")
    (path,) = animate(result, tmp_path, formats=("mp4",), max_frames=10, fps=FPS)
    assert path == tmp_path / "animation.mp4"
    assert path.read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_without_ffmpeg_the_mp4_is_skipped_with_a_warning(result, tmp_path, monkeypatch,
                                                           caplog):
    monkeypatch.setattr(animation, "ffmpeg_executable", lambda: None)
    with caplog.at_level(logging.WARNING, logger="eospp.results.animation"):
        paths = animate(result, tmp_path, max_frames=3, fps=FPS)
    assert paths == [tmp_path / "animation.gif"]
    assert "animation.mp4 skipped" in caplog.text
    assert not (tmp_path / "animation.mp4").exists()


def test_an_unknown_format_is_refused(result, tmp_path):
    with pytest.raises(ValueError, match="formats: unknown format 'avi'"):
        animate(result, tmp_path, formats=("gif", "avi"))


def test_a_collision_names_what_collided(result):
    crashed = dataclasses.replace(result, outcome="collision", collision="UAV 2 and UAV 5")
    assert animation.outcome_text(crashed) == "collision at step 30 (6.0 s)\nUAV 2 and UAV 5"


def test_a_saved_run_gives_the_same_frames(result, tmp_path):
    from eospp.results.storage import load_result, save_trajectory

    save_trajectory(result, tmp_path / "trajectory.npz")
    loaded = load_result(tmp_path / "trajectory.npz")
    for step in frame_steps(result.steps, 4):
        a, b = frame_data(result, int(step)), frame_data(loaded, int(step))
        for name in ("positions", "active", "trails", "obstacle_centers", "wind"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert (a.step, a.time, a.outcome) == (b.step, b.time, b.outcome)
    assert animation.outcome_text(loaded) == animation.outcome_text(result)


def test_the_animation_takes_its_mode_from_the_umask(tmp_path) -> None:
    import os
    import stat

    from eospp.results.animation import animate

    sc = eospp.builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3))
    result = eospp.run(sc, "eospp", seed=0, budget=eospp.Budget(generations=1))
    mask = os.umask(0o022)
    try:
        (path,) = animate(result, tmp_path, formats=("gif",))
    finally:
        os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_a_3d_run_is_animated_from_the_top_with_its_height_as_colour(tmp_path):
    run3d = eospp.run(eospp.builtin_scenario("3d-city"), "capt", seed=0)  # into a building
    first, last = frame_data(run3d, 0), frame_data(run3d, run3d.steps)
    assert first.positions.shape == (27, 2) and first.trails.shape[2] == 2
    assert np.array_equal(last.heights, run3d.positions[-1, :, 2])
    scene = _Scene(run3d)
    scene.update(first)
    low = scene.uavs.get_facecolor().copy()
    moved = dataclasses.replace(first, heights=first.heights + 15.0)  # same x, y, higher
    scene.update(moved)
    assert not np.allclose(scene.uavs.get_facecolor(), low)  # the fill is the height
    # a lit 3D run (a show's lights fill the UAVs, no height scale) still draws its buildings
    lit3d = _Scene(run3d, np.zeros((run3d.steps + 1, 27, 3), np.uint8))
    for drawn in (scene, lit3d):
        labels = [p.get_label() for p in drawn.fig.axes[0].patches]
        assert labels.count("building") == 1 and len(labels) >= 2 * len(run3d.cylinder_radii)
    assert lit3d.height_colors is None and scene.height_colors is not None
    (path,) = animate(run3d, tmp_path, formats=["gif"], max_frames=3)
    assert Image.open(path).n_frames >= 3


@pytest.fixture(scope="module")
def lit():
    from pathlib import Path

    from eospp.scenario import parse_scenario

    text = (Path(__file__).parent / "test_show_export.py").read_text()
    scenario = parse_scenario(text.split('SHOW = """')[1].split('"""')[0])
    return scenario, eospp.run(scenario, "eospp", seed=2, budget=eospp.Budget(generations=4))


def test_a_show_frame_draws_the_current_legs_targets_and_the_lights(lit):
    from eospp.results.lights import light_keys, sample_colors, target_colors

    scenario, result = lit
    colors = target_colors(scenario)
    lights = sample_colors(light_keys(result, colors), len(result.positions))
    scene = _Scene(result, lights, colors)
    second = int(np.flatnonzero(result.assignment[:, 0] >= 6)[0])
    for k in (0, second, result.steps):
        scene.update(frame_data(result, k))
        rows = result.assignment[k]
        np.testing.assert_array_equal(scene.targets.get_offsets(),
                                      result.target_points[rows, :2])
        np.testing.assert_allclose(scene.targets.get_facecolors()[:, :3], colors[rows] / 255)
        np.testing.assert_allclose(scene.uavs.get_facecolors()[:, :3], lights[k] / 255)


def test_the_outcome_and_the_legend_sit_outside_the_axes(lit):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    _, result = lit
    scene = _Scene(result)
    scene.update(frame_data(result, result.steps))
    FigureCanvasAgg(scene.fig).draw()
    renderer = scene.fig.canvas.get_renderer()
    axes = scene.fig.axes[0].get_window_extent(renderer)
    outcome = scene.outcome.get_window_extent(renderer)
    assert scene.outcome.get_visible() and outcome.y0 >= axes.y1
    legend = scene.fig.axes[0].get_legend().get_window_extent(renderer)
    assert legend.y1 <= axes.y0
