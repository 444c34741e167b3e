"""Show exports with lights: the waypoints' colours fade over each transition, and every
file (our CSV, the .skyc with its light bytecode, Skybrush's zipped CSV, the Crazyflie
polynomials) read back by our own readers agrees with the run and with each other."""

from __future__ import annotations

import json

import numpy as np
import pytest

import eospp
from eospp.results.crazyflie import (
    CRAZYFLIE_HEADER,
    MAX_PIECES,
    Pieces,
    evaluate,
    read_pieces,
    write_crazyflie,
)
from eospp.results.export import (
    export_run,
    parse_formats,
    read_csv_dir,
    read_skyc,
    sample_show,
    sample_show_colors,
)
from eospp.results.lights import (
    LIGHT_UNIT,
    LightKeys,
    light_keys,
    light_program,
    play_light_program,
    read_light_program,
    sample_colors,
    target_colors,
)
from eospp.results.skybrush import SKYBRUSH_CSV_HEADER, read_skybrush_csv
from eospp.scenario import ScenarioError, parse_scenario

MM = 1e-3  # m
FIT = 0.02  # m, the Crazyflie fit's goal

SHOW = """
name = "lit"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0]]
[swarm]
start = { kind = "grid", rows = 2, cols = 3, spacing = 4.0, center = [20.0, 20.0] }
[[swarm.waypoints]]
kind = "line"
count = 6
spacing = 4.0
center = [20.0, 12.0]
hold = 0.4
color = "#FF0000"
[[swarm.waypoints]]
kind = "grid"
rows = 2
cols = 3
spacing = 4.0
center = [20.0, 26.0]
hold = 0.4
colors = ["#0000ff", "#0000ff", "#0000ff", "#00ff00", "#00ff00", "#00ff00"]
[limits]
tau = 0.2
speed_levels = [0.0, 0.75, 1.5, 2.0]
d_uav = 1.5
[run]
max_steps = 200
[dynamics]
max_acceleration = 1.5
"""


@pytest.fixture(scope="module")
def lit() -> tuple[eospp.Scenario, eospp.RunResult]:
    scenario = parse_scenario(SHOW)
    return scenario, eospp.run(scenario, "eospp", seed=2, budget=eospp.Budget(generations=4))


@pytest.fixture(scope="module")
def exported(lit, tmp_path_factory):
    scenario, result = lit
    out = tmp_path_factory.mktemp("show")
    export_run(result, out, "csv,skyc,skybrush-csv,crazyflie", colors=target_colors(scenario))
    return out


def test_the_scenario_reads_a_waypoints_colour_or_one_a_point():
    s = parse_scenario(SHOW)
    assert s.waypoints[0].colors == ("#ff0000",)
    assert s.waypoints[1].colors[3] == "#00ff00" and len(s.waypoints[1].colors) == 6
    rows = target_colors(s)
    assert rows.shape == (12, 3)
    assert rows[:6].tolist() == [[255, 0, 0]] * 6
    assert rows[9].tolist() == [0, 255, 0]


@pytest.mark.parametrize("edit, message", [
    (('color = "#FF0000"', 'color = "red"'), r"swarm.waypoints\[0\].color: must be a colour"),
    (('color = "#FF0000"', 'color = "#ff0000"\ncolors = ["#ff0000"]'), "color or colors"),
    (('"#00ff00", "#00ff00"]', '"#00ff00"]'),
     r"swarm.waypoints\[1\].colors: has 5 colours for 6 points"),
    (('color = "#FF0000"', "color = 3"), "got an integer"),
])
def test_a_bad_colour_is_one_line_naming_the_field(edit, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(SHOW.replace(*edit))


def test_each_drone_fades_linearly_from_its_old_colour_to_its_new_target_s(lit):
    scenario, result = lit
    assert result.success
    colors = target_colors(scenario)
    keys = light_keys(result, colors)
    rgb = sample_colors(keys, len(result.positions))
    first_leg_2 = int(np.flatnonzero(result.assignment[:, 0] >= 6)[0])
    for uav, key in enumerate(keys):
        assert rgb[0, uav].tolist() == [255, 0, 0]
        final = colors[result.assignment[-1, uav]]
        assert rgb[-1, uav].tolist() == final.tolist()
        # red until the second leg begins, then a fade whose end is the arrival
        assert np.all(rgb[:first_leg_2, uav] == [255, 0, 0])
        end = key.samples[np.flatnonzero(key.samples >= first_leg_2)[0]]
        gap = np.linalg.norm(result.positions[end, uav] -
                             result.target_points[result.assignment[end, uav]])
        assert gap <= result.arrival_tolerance
        fade = rgb[first_leg_2 - 1:end + 1, uav].astype(float)
        expected = np.linspace([255, 0, 0], final, len(fade))
        assert np.max(np.abs(fade - expected)) <= 0.5 + 1e-9
        assert end - first_leg_2 >= 1  # it fades while it flies, not in one jump


def test_the_light_bytecode_is_skybrush_s_and_plays_back_our_keys():
    key = LightKeys(np.array([0, 3, 700, 701]),
                    np.array([[10, 20, 30], [10, 20, 30], [200, 0, 100], [0, 0, 0]],
                             dtype=np.uint8))
    code = light_program(key, 0.2)
    # SET_COLOR 10 20 30 for 0; SLEEP 30 units; FADE_TO_COLOR over 6970 units = two varint
    # bytes (6970 = 0x1B3A: 0xBA 0x36); FADE_TO_COLOR over 10 units; END
    assert code == bytes([0x04, 10, 20, 30, 0, 0x02, 30, 0x08, 200, 0, 100, 0xBA, 0x36,
                          0x08, 0, 0, 0, 10, 0x00])
    t, _ = read_light_program(code)
    assert t[-1] == pytest.approx(701 * 0.2)
    played = play_light_program(code, np.array([0.0, 0.6, 0.6 + 0.5 * 139.4, 140.2]))
    np.testing.assert_allclose(played, [[10, 20, 30], [10, 20, 30], [105, 10, 65], [0, 0, 0]],
                               atol=1e-9)
    with pytest.raises(ValueError, match="0x0c"):
        read_light_program(bytes([0x0C, 0x00]))


def test_light_times_round_to_20_ms_from_the_start_not_step_by_step():
    key = LightKeys(np.arange(0, 301, 100), np.zeros((4, 3), dtype=np.uint8))
    t, _ = read_light_program(light_program(key, 1 / 30))
    assert abs(t[-1] - 10.0) <= LIGHT_UNIT / 2


def test_skybrush_csv_and_skyc_agree_within_a_millimetre_and_in_colour(lit, exported):
    _, result = lit
    zipped = read_skybrush_csv(exported / "skybrush.zip")
    assert zipped.names == [f"drone_{i:03d}" for i in range(6)]
    spec = read_skyc(exported / "show.skyc")
    assert np.max(np.abs(sample_show(spec, zipped.t) - zipped.positions)) <= MM
    assert np.max(np.abs(zipped.positions[..., :2] - result.positions)) <= MM
    # the player fades in real numbers; the CSVs hold them rounded to 0-255
    assert np.max(np.abs(sample_show_colors(spec, zipped.t) - zipped.colors)) <= 0.5 + 1e-9
    ours = read_csv_dir(exported / "csv")
    assert np.array_equal(ours.colors, zipped.colors)
    assert np.max(np.abs(ours.positions - zipped.positions)) <= MM
    assert len({tuple(c) for c in zipped.colors.reshape(-1, 3).tolist()}) > 3  # fades


def test_skybrush_csv_is_what_studio_s_importer_parses(exported):
    import zipfile

    with zipfile.ZipFile(exported / "skybrush.zip") as zf:
        lines = zf.read("drone_000.csv").decode("ascii").splitlines()
    assert lines[0] == SKYBRUSH_CSV_HEADER == "Time_msec,x,y,z,Red,Green,Blue"
    ms, _, _, z, r, g, b = lines[2].split(",")
    assert ms == "200"  # τ = 0.2 s is 200 ms, an integer
    assert [int(v) for v in (r, g, b)] == [255, 0, 0]
    assert float(z) == 10.0


def test_crazyflie_pieces_fit_the_flown_path_within_2_cm(lit, exported):
    _, result = lit
    fit = json.loads((exported / "crazyflie" / "fit.json").read_text())
    assert fit["max_error"] <= FIT and fit["degree"] == 7
    xyz = read_csv_dir(exported / "csv").positions
    t = np.arange(len(xyz)) * result.tau
    dense = np.linspace(0.0, t[-1], 8 * len(t))
    for uav, drone in enumerate(fit["drones"]):
        parts = [read_pieces(exported / "crazyflie" / u["file"]) for u in drone["uploads"]]
        assert all(len(p.durations) <= MAX_PIECES for p in parts)
        pieces = Pieces(np.concatenate([p.durations for p in parts]),
                        np.concatenate([p.coefficients for p in parts]))
        assert np.sum(pieces.durations) == pytest.approx(t[-1], abs=1e-6)
        assert np.all(pieces.coefficients[:, 3] == 0.0)  # yaw
        flown = np.column_stack([np.interp(dense, t, xyz[:, uav, a]) for a in range(3)])
        err = np.linalg.norm(evaluate(pieces, dense, float32=True) - flown, axis=1)
        assert err.max() <= FIT, uav
    header = (exported / "crazyflie" / "drone_000_0.csv").read_text().splitlines()[0]
    assert header == CRAZYFLIE_HEADER and header.count(",") == 32
    assert header.startswith("Duration,x^0,x^1") and header.endswith("yaw^7")


def test_a_long_winding_path_is_split_into_uploads_of_at_most_31_pieces(tmp_path):
    t = np.arange(0, 601) * 0.2  # 120 s
    wind = np.column_stack([20 + 8 * np.sin(t / 1.5), 20 + 8 * np.sin(t / 2.3),
                            10 + 2 * np.sin(t / 3.1)])
    paths = write_crazyflie(wind[:, None, :], t, ["drone_000"], tmp_path)
    fit = json.loads(paths[-1].read_text())
    drone = fit["drones"][0]
    assert drone["pieces"] > MAX_PIECES and len(drone["uploads"]) >= 2
    assert [u["pieces"] for u in drone["uploads"]][:-1] == [MAX_PIECES] * (
        len(drone["uploads"]) - 1)
    start = 0.0
    for u in drone["uploads"]:  # each upload starts where the one before ends
        assert u["start"] == pytest.approx(start)
        part = read_pieces(tmp_path / u["file"])
        assert len(part.durations) == u["pieces"]
        begin = evaluate(part, np.array([0.0]))[0]
        np.testing.assert_allclose(begin, [np.interp(start, t, wind[:, a]) for a in range(3)],
                                   atol=FIT)
        start += u["duration"]
    assert fit["max_error"] <= FIT


def test_the_new_formats_are_known_and_a_misspelt_one_names_them():
    assert parse_formats("csv,skyc,skybrush-csv,crazyflie") == (
        "csv", "skyc", "skybrush-csv", "crazyflie")
    with pytest.raises(ValueError, match="skybrush-csv, crazyflie"):
        parse_formats("skybrush_csv")


def test_a_sharp_turn_is_fitted_within_2_cm_by_repeating_the_knots_there():
    """A right-angle turn at 2 m/s in one step: no smooth spline follows it within 2 cm
    (5.2 cm with simple knots); repeated knots there (the path stays C²) do."""
    from eospp.results.crazyflie import fit_pieces

    t = np.arange(0, 51) * 0.2
    corner = np.column_stack([np.where(t < 5, 2 * t, 10.0), np.where(t < 5, 0.0, 2 * (t - 5)),
                              np.full_like(t, 10.0)])
    pieces, error = fit_pieces(t, corner)
    assert error <= FIT
    dense = np.linspace(0, 10, 2001)
    flown = np.column_stack([np.interp(dense, t, corner[:, a]) for a in range(3)])
    assert np.linalg.norm(evaluate(pieces, dense, float32=True) - flown, axis=1).max() <= FIT
    # continuous position, velocity and acceleration from piece to piece
    for order in range(3):  # np.polyval takes the highest power first
        left = [np.polyval(np.polyder(c[a][::-1], order), d)
                for c, d in zip(pieces.coefficients[:-1], pieces.durations[:-1], strict=True)
                for a in range(3)]
        right = [np.polyval(np.polyder(c[a][::-1], order), 0.0)
                 for c in pieces.coefficients[1:] for a in range(3)]
        np.testing.assert_allclose(left, right, atol=1e-6 * 10 ** order, err_msg=str(order))


SHOW_3D = """
name = "lit3d"
[workspace]
bounds = [[0.0, 30.0], [0.0, 30.0], [0.0, 20.0]]
[swarm]
start = { kind = "grid", rows = 2, cols = 3, spacing = 4.0, center = [15.0, 8.0, 5.0] }
[[swarm.waypoints]]
kind = "grid"
rows = 2
cols = 3
spacing = 4.0
center = [15.0, 16.0, 9.0]
hold = 0.4
color = "#ff0000"
[[swarm.waypoints]]
kind = "grid"
rows = 2
cols = 3
spacing = 4.0
center = [15.0, 22.0, 12.0]
color = "#0000ff"
[limits]
tau = 0.2
speed_levels = [0.0, 0.75, 1.5, 2.0]
max_vertical_speed = 1.0
[run]
max_steps = 200
"""


def test_a_3d_show_is_lit_in_every_file_and_view(tmp_path):
    """In 3D the flown z goes to the files, and the views fill each drone with its light
    (not its height) once the show has colours."""
    from eospp.results.animation import _Scene, frame_data
    from eospp.results.replay import replay_data

    scenario = parse_scenario(SHOW_3D)
    result = eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=3))
    assert result.success and result.dimension == 3
    colors = target_colors(scenario)
    export_run(result, tmp_path, "skyc,skybrush-csv", colors=colors)
    zipped = read_skybrush_csv(tmp_path / "skybrush.zip")
    assert np.max(np.abs(zipped.positions - result.positions)) <= MM
    assert zipped.colors[0].tolist() == [[255, 0, 0]] * 6
    assert zipped.colors[-1].tolist() == [[0, 0, 255]] * 6
    spec = read_skyc(tmp_path / "show.skyc")
    assert np.max(np.abs(sample_show_colors(spec, zipped.t) - zipped.colors)) <= 0.5 + 1e-9
    lights = sample_colors(light_keys(result, colors), len(result.positions))
    scene = _Scene(result, lights, colors)
    assert len(scene.fig.axes) == 1  # no height colour bar
    scene.update(frame_data(result, result.steps))
    np.testing.assert_allclose(scene.uavs.get_facecolors()[:, :3], lights[-1] / 255)
    data = replay_data(result, colors)
    assert len(data["lights"]) == 6 and data["target_colors"][:3] == [255, 0, 0]


def test_a_second_crazyflie_export_removes_only_its_own_stale_uploads(tmp_path):
    t = np.arange(0, 11) * 0.2
    line = np.column_stack([t, t, np.full_like(t, 10.0)])
    write_crazyflie(np.stack([line, line + 5], axis=1), t, ["drone_000", "drone_001"],
                    tmp_path)
    (tmp_path / "notes.csv").write_text("the user's own\n")
    write_crazyflie(line[:, None, :], t, ["drone_000"], tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drone_000_0.csv", "fit.json",
                                                         "notes.csv"]


def test_crazyflie_uploads_follow_the_legs(lit, exported):
    """Each leg's first sample ends a piece and no upload spans two legs: a show operator
    starts each leg's trajectory when the leg begins."""
    _, result = lit
    fit = json.loads((exported / "crazyflie" / "fit.json").read_text())
    legs = result.legs()
    begins = {int(k): float(np.flatnonzero(legs == k)[0] * result.tau)
              for k in np.unique(legs)}
    for drone in fit["drones"]:
        seen = [u["leg"] for u in drone["uploads"]]
        assert seen == sorted(seen) and set(seen) == set(begins)
        for leg, start in begins.items():
            first = next(u for u in drone["uploads"] if u["leg"] == leg)
            assert first["start"] == pytest.approx(start, abs=1e-9)


def test_fit_json_gives_the_polynomials_speed_and_acceleration(tmp_path):
    """fit.json's extremes are those of the polynomials written (what the Crazyflie flies),
    and the derivatives are the polynomials' own (x = t³: 3t², 6t)."""
    t = np.arange(0, 41) * 0.2
    ramp = np.column_stack([0.1 * t ** 2, np.zeros_like(t), np.full_like(t, 10.0)])
    write_crazyflie(ramp[:, None, :], t, ["drone_000"], tmp_path)
    fit = json.loads((tmp_path / "fit.json").read_text())
    pieces = read_pieces(tmp_path / "drone_000_0.csv")
    dense = np.linspace(0.0, 8.0, 4001)
    speed = np.linalg.norm(evaluate(pieces, dense, derivative=1), axis=1).max()
    accel = np.linalg.norm(evaluate(pieces, dense, derivative=2), axis=1).max()
    assert fit["max_speed"] == pytest.approx(speed, rel=1e-3)
    assert fit["max_acceleration"] == pytest.approx(accel, rel=1e-2)
    assert fit["max_speed"] == pytest.approx(1.6, rel=0.05)  # 0.2 t at t = 8 s
    wave = Pieces(np.array([2.0]), np.zeros((1, 4, 8)))
    wave.coefficients[0, 0, 3] = 1.0  # x = t³
    tt = np.array([0.5, 1.0, 1.5])
    np.testing.assert_allclose(evaluate(wave, tt, derivative=1)[:, 0], 3 * tt ** 2)
    np.testing.assert_allclose(evaluate(wave, tt, derivative=2)[:, 0], 6 * tt)
