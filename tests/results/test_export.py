"""Exports for drone-show tools: CSV and Skybrush files read back equal to the run, and the
show safety report agrees with a brute-force computation."""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

import eospp
from eospp.results.export import (
    DEFAULT_ALTITUDE,
    MAX_SEGMENT_S,
    ShowLimits,
    export_run,
    keypoint_steps,
    parse_formats,
    read_csv_dir,
    read_skyc,
    safety_report,
    sample_show,
    show_positions,
    write_safety_report,
    write_skyc,
)

MM = 1e-3  # m, the export's accuracy goal


@pytest.fixture(scope="module")
def small_run() -> eospp.RunResult:
    scenario = eospp.builtin_scenario("calm")
    scenario = dataclasses.replace(scenario, run=dataclasses.replace(scenario.run, max_steps=30))
    return eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=5))


def step_times(result: eospp.RunResult) -> np.ndarray:
    return np.arange(result.steps + 1) * result.tau


def test_csv_reads_back_as_the_run_within_a_millimetre(small_run, tmp_path):
    export_run(small_run, tmp_path, ["csv"])
    files = sorted(p.name for p in (tmp_path / "csv").iterdir())
    assert files == [f"drone_{i:03d}.csv" for i in range(small_run.positions.shape[1])]
    header = (tmp_path / "csv" / "drone_000.csv").read_text().splitlines()[0]
    assert header == "t,x,y,z,red,green,blue"
    back = read_csv_dir(tmp_path / "csv")
    np.testing.assert_allclose(back.t, step_times(small_run), atol=1e-6)
    assert np.max(np.abs(back.positions[..., :2] - small_run.positions)) <= MM
    assert np.all(back.positions[..., 2] == DEFAULT_ALTITUDE)


def test_skyc_is_a_zip_holding_a_version_1_outdoor_show_of_every_uav(small_run, tmp_path):
    export_run(small_run, tmp_path, "skyc")
    with zipfile.ZipFile(tmp_path / "show.skyc") as zf:
        assert zf.namelist() == ["show.json"]
        assert zf.getinfo("show.json").date_time == (1980, 1, 1, 0, 0, 0)  # not the clock's
        spec = json.loads(zf.read("show.json"))
    assert spec["version"] == 1
    assert spec["environment"]["type"] == "outdoor"
    drones = spec["swarm"]["drones"]
    assert len(drones) == small_run.positions.shape[1]
    for i, drone in enumerate(drones):
        settings = drone["settings"]
        assert drone["type"] == "generic" and settings["name"] == f"drone_{i:03d}"
        trajectory = settings["trajectory"]
        assert trajectory["version"] == 1
        times = [p[0] for p in trajectory["points"]]
        assert times[0] == 0.0 and times[-1] == pytest.approx(small_run.steps * small_run.tau)
        assert np.all(np.diff(times) > 0)
        assert all(len(p[1]) == 3 and p[2] == [] for p in trajectory["points"])
        assert settings["home"] == [*trajectory["points"][0][1][:2], 0.0]
    assert read_skyc(tmp_path / "show.skyc") == spec


def test_skyc_reads_back_as_the_run_within_a_millimetre(small_run, tmp_path):
    export_run(small_run, tmp_path, "skyc")
    back = sample_show(read_skyc(tmp_path / "show.skyc"), step_times(small_run))
    assert np.max(np.abs(back[..., :2] - small_run.positions)) <= MM
    assert np.all(back[..., 2] == DEFAULT_ALTITUDE)


def test_straight_constant_velocity_steps_merge_into_segments_without_losing_a_millimetre(
        tmp_path):
    tau = 0.2
    steps = 800  # 160 s: the hover is longer than one segment may be
    k = np.arange(steps + 1)[:, None]
    straight = np.hstack([30.0 + 0.4 * np.minimum(k, 50), 30.0 + 0.0 * k])  # then hovers
    wiggle = np.hstack([10.0 + 0.3 * k, 5.0 + 0.05 * np.sin(k)])  # turns every step
    positions = np.stack([straight, wiggle], axis=1)  # (T+1, 2, 2)
    kept = keypoint_steps(show_positions(positions), tau)
    assert len(kept[0]) < 10 and len(kept[1]) == steps + 1
    write_skyc(positions, tau, tmp_path / "show.skyc")
    spec = read_skyc(tmp_path / "show.skyc")
    times = [p[0] for p in spec["swarm"]["drones"][0]["settings"]["trajectory"]["points"]]
    assert max(np.diff(times)) <= MAX_SEGMENT_S + 1e-9
    back = sample_show(spec, np.arange(steps + 1) * tau)
    assert np.max(np.abs(back[..., :2] - positions)) <= MM


def test_3d_positions_are_exported_with_their_own_heights(tmp_path):
    rng = np.random.default_rng(3)
    positions = np.cumsum(rng.normal(0.0, 0.3, (21, 4, 3)), axis=0)
    positions[..., 2] += 20.0
    write_skyc(positions, 0.2, tmp_path / "show.skyc", altitude=99.0)
    back = sample_show(read_skyc(tmp_path / "show.skyc"), np.arange(21) * 0.2)
    assert np.max(np.abs(back - positions)) <= MM


def test_unknown_format_is_a_value_error_naming_it_and_writes_nothing(small_run, tmp_path):
    with pytest.raises(ValueError, match="'kml'"):
        export_run(small_run, tmp_path, "csv,kml")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="no format"):
        parse_formats(" , ")
    assert parse_formats("SKYC, csv,skyc") == ("skyc", "csv")


def test_the_same_run_exports_the_same_bytes(small_run, tmp_path):
    for name in ("a", "b"):
        export_run(small_run, tmp_path / name, ("csv", "skyc"))
        write_safety_report(small_run, tmp_path / name)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert Path("show.skyc") in files and Path("safety.json") in files
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel


def closest_in_step(a0, a1, b0, b1) -> tuple[float, float]:
    """(distance, fraction s) of the closest approach of two points moving linearly
    a0 -> a1 and b0 -> b1 over one step, by plain arithmetic: the squared distance is a
    quadratic in s, so its minimum over [0, 1] is at an end or at its vertex."""
    r = [float(p - q) for p, q in zip(a0, b0, strict=True)]
    d = [float((p1 - p0) - (q1 - q0)) for p0, p1, q0, q1 in zip(a0, a1, b0, b1, strict=True)]
    dd = sum(x * x for x in d)
    rd = sum(x * y for x, y in zip(r, d, strict=True))
    options = [0.0, 1.0] + ([min(max(-rd / dd, 0.0), 1.0)] if dd > 0 else [])
    return min((math.sqrt(sum((x + s * y) ** 2 for x, y in zip(r, d, strict=True))), s)
               for s in options)


def brute_force_safety(xyz: np.ndarray, tau: float) -> dict:
    """Every pair over every step, every UAV at every step, by plain loops."""
    samples, n = xyz.shape[:2]
    best = (np.inf, None, None, None)
    for k in range(samples - 1):
        for i, j in combinations(range(n), 2):
            d, s = closest_in_step(xyz[k, i], xyz[k + 1, i], xyz[k, j], xyz[k + 1, j])
            if (d, k + s) < (best[0], best[3] if best[3] is not None else np.inf):
                best = (d, k, [i, j], k + s)
    vel = [[(xyz[k + 1, u] - xyz[k, u]) / tau for u in range(n)] for k in range(samples - 1)]
    rest = [np.zeros(3)] * n
    padded = [rest, *vel, rest]
    acc = [[float(np.linalg.norm(padded[k + 1][u] - padded[k][u])) / tau for u in range(n)]
           for k in range(samples)]
    horiz = [[float(np.hypot(v[0], v[1])) for v in row] for row in vel]
    vert = [[abs(float(v[2])) for v in row] for row in vel]

    def argmax(table):
        flat = [(value, k, u) for k, row in enumerate(table) for u, value in enumerate(row)]
        value, k, u = max(flat, key=lambda x: (x[0], -x[1], -x[2]))
        return value, k, u

    return {"min_distance": best, "max_horizontal_speed": argmax(horiz),
            "max_vertical_speed": argmax(vert), "max_acceleration": argmax(acc)}


@pytest.mark.parametrize("uavs", [2, 7, 80])
def test_safety_extremes_match_a_brute_force_computation(uavs):
    rng = np.random.default_rng(uavs)
    tau = 0.2
    xyz = rng.uniform(0.0, 3.0 * uavs ** 0.5, (1, uavs, 3)) + np.cumsum(
        rng.normal(0.0, 0.4, (9, uavs, 3)), axis=0)
    report = safety_report(xyz, tau)
    expected = brute_force_safety(xyz, tau)
    dist = report["checks"]["min_distance"]
    value, k, pair, when = expected["min_distance"]
    assert dist["value"] == pytest.approx(value, abs=1e-12)
    assert (dist["step"], dist["uavs"]) == (k, pair)
    assert dist["t"] == pytest.approx(when * tau, abs=1e-9)
    samples = report["series"]["min_distance"]
    assert dist["value"] <= min(samples)  # the motion between samples is checked too
    for key in ("max_horizontal_speed", "max_vertical_speed", "max_acceleration"):
        value, k, uav = expected[key]
        check = report["checks"][key]
        assert check["value"] == pytest.approx(value, rel=1e-12), key
        assert (check["step"], check["uav"]) == (k, uav), key
        assert check["ok"] == (value <= check["limit"]), key
    assert len(report["series"]["min_distance"]) == 9
    assert len(report["series"]["min_distance_over_step"]) == 8
    assert min(report["series"]["min_distance_over_step"]) == pytest.approx(dist["value"])


def test_limits_decide_which_extremes_break_them():
    # two UAVs 2 m apart, flying side by side at 3 m/s for 4 steps, then hovering (all the
    # numbers are exact in binary, so the two 12 m/s² accelerations tie exactly)
    k = np.minimum(np.arange(8), 4)[:, None] * 0.75
    positions = np.stack([np.hstack([k, 0 * k]), np.hstack([k, 0 * k + 2.0])], axis=1)
    strict = safety_report(positions, 0.25)
    assert not strict["ok"]
    assert not strict["checks"]["min_distance"]["ok"]
    assert strict["checks"]["min_distance"]["violations"] == 7  # every step
    assert strict["checks"]["max_horizontal_speed"]["ok"]  # 3 m/s ≤ 10 m/s
    assert strict["checks"]["max_acceleration"]["value"] == 12.0  # 0 → 3 m/s in 0.25 s
    assert strict["checks"]["max_acceleration"]["t"] == 0.0  # tie with t = 1 s: the earliest
    assert strict["checks"]["max_acceleration"]["violations"] == 2
    loose = safety_report(positions, 0.25, ShowLimits(min_distance=1.5, max_acceleration=20.0))
    assert loose["ok"]
    slow = safety_report(positions, 0.25, ShowLimits(max_horizontal_speed=2.5))
    assert slow["checks"]["max_horizontal_speed"]["violations"] == 4


def test_coincident_drones_are_at_distance_zero():
    positions = np.array([[[1.0, 1.0], [1.0, 1.0], [5.0, 5.0]]])
    check = safety_report(positions, 0.2)["checks"]["min_distance"]
    assert check["value"] == 0.0 and check["uavs"] == [0, 1]


def test_safety_report_files_are_written_beside_the_exports(small_run, tmp_path):
    paths = write_safety_report(small_run, tmp_path, ShowLimits(min_distance=1.5))
    assert [p.name for p in paths] == ["safety.json", "safety.md", "safety.png"]
    assert (tmp_path / "safety.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads((tmp_path / "safety.json").read_text())
    assert report["uavs"] == small_run.positions.shape[1]
    assert report["steps"] == small_run.steps
    assert report["limits"]["min_distance"] == 1.5
    text = (tmp_path / "safety.md").read_text()
    for label in ("minimum distance", "horizontal speed", "vertical speed", "acceleration"):
        assert f"| {label} |" in text


@pytest.mark.parametrize("field, value", [("min_distance", 0.0), ("max_acceleration", -1.0),
                                          ("max_vertical_speed", float("nan"))])
def test_limits_must_be_positive_and_finite(field, value):
    with pytest.raises(ValueError, match=field):
        ShowLimits(**{field: value})


def test_positions_of_the_wrong_shape_are_a_value_error():
    with pytest.raises(ValueError, match="positions"):
        show_positions(np.zeros((5, 3, 4)))
    with pytest.raises(ValueError, match="tau"):
        safety_report(np.zeros((5, 3, 2)), 0.0)


def test_the_broad_phase_misses_no_pair_that_comes_closer(rng):
    """Per step, the report's closest approach equals that of every pair, found by brute
    force with the same closed form, in a crowd where one drone is a thousand times faster
    than the rest and most hover (the broad phase's worst cases)."""
    from eospp.geometry.distance import segment_min_distance
    from eospp.results.export import closest_approaches

    n, steps = 120, 6
    xyz = np.repeat(rng.uniform(0.0, 40.0, (1, n, 3)), steps + 1, axis=0)
    moving = rng.random(n) < 0.4
    xyz[:, moving] += np.cumsum(rng.normal(0.0, 0.3, (steps + 1, moving.sum(), 3)), axis=0)
    xyz[:, 0] = np.linspace([-200.0, 20.0, 20.0], [240.0, 20.0, 20.0], steps + 1)  # 73 m a step
    xyz[3, 5] = xyz[3, 6]  # two coincident at a sample
    found = closest_approaches(xyz)
    i, j = np.triu_indices(n, k=1)
    for k in range(steps):
        every = segment_min_distance(xyz[k, i], xyz[k + 1, i], xyz[k, j], xyz[k + 1, j])
        assert found.step_distance[k] == every.min(), k
        best = np.flatnonzero(every == every.min())[0]
        assert found.step_pairs[k].tolist() == [i[best], j[best]], k
    assert found.step_distance[2] == 0.0 or found.step_distance[3] == 0.0


def test_the_report_fails_a_pass_between_samples_that_the_samples_miss():
    # two drones swap places head on in one 2 s step: 8 m apart at both samples
    positions = np.array([[[0.0, 0.0], [8.0, 0.0]], [[8.0, 0.0], [0.0, 0.0]]])
    report = safety_report(positions, 2.0)
    assert report["series"]["min_distance"] == [8.0, 8.0]
    check = report["checks"]["min_distance"]
    assert check["value"] == 0.0 and check["t"] == 1.0 and not check["ok"]
    assert not report["ok"]
    assert report["failures"] == ["minimum distance 0.000 m at t = 1.00 s (UAV 0, 1) breaks "
                                  "the limit ≥ 3 m"]


def test_an_export_over_an_earlier_larger_one_removes_only_its_stale_drone_files(tmp_path):
    from eospp.results.export import write_csv

    big = np.zeros((3, 12, 2)) + np.arange(12)[None, :, None] * 4.0
    write_csv(big, 0.2, tmp_path)
    for other in ("drone_0013.csv", "drone_x.csv", "notes.txt"):
        (tmp_path / other).write_text("not the export's\n")
    written = write_csv(big[:, :3], 0.2, tmp_path)
    assert [p.name for p in written] == ["drone_000.csv", "drone_001.csv", "drone_002.csv"]
    assert {p.name for p in tmp_path.iterdir()} == {
        "drone_000.csv", "drone_001.csv", "drone_002.csv", "drone_0013.csv", "drone_x.csv",
        "notes.txt"}
    assert read_csv_dir(tmp_path).positions.shape == (3, 3, 3)


def test_the_reader_orders_drones_by_index_and_refuses_a_gap(tmp_path):
    from eospp.results.export import drone_files

    for uav in (1000, 100, 101, 0, 999):
        (tmp_path / f"drone_{uav:03d}.csv").write_text("")
    assert list(drone_files(tmp_path)) == [0, 100, 101, 999, 1000]  # not name order
    with pytest.raises(ValueError, match=r"drone_001\.csv is missing"):
        read_csv_dir(tmp_path)


def test_export_refuses_a_symlinked_csv_folder_before_writing(small_run, tmp_path):
    from eospp.results.files import FolderRefused

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "csv").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(FolderRefused, match="csv is a symbolic link"):
        export_run(small_run, tmp_path / "out", "skyc,csv")
    assert list(elsewhere.iterdir()) == [] and sorted(
        p.name for p in (tmp_path / "out").iterdir()) == ["csv"]


def test_a_2d_run_is_exported_at_its_recorded_altitude_unless_told(small_run, tmp_path):
    high = dataclasses.replace(small_run, altitude=50.0)
    export_run(high, tmp_path / "own", "csv")
    assert np.all(read_csv_dir(tmp_path / "own" / "csv").positions[..., 2] == 50.0)
    export_run(high, tmp_path / "told", "csv", altitude=12.5)
    assert np.all(read_csv_dir(tmp_path / "told" / "csv").positions[..., 2] == 12.5)
    assert small_run.altitude == DEFAULT_ALTITUDE  # calm's [plant] altitude, recorded
    older = dataclasses.replace(small_run, altitude=None)  # a record from before the field
    write_safety_report(older, tmp_path / "older")
    assert json.loads((tmp_path / "older" / "safety.json").read_text())["uavs"] == 9


def test_the_safety_page_plots_the_continuous_minimum_and_fails_a_pass_between_samples():
    """The page a show team files: the distance panel draws the least distance over each
    step (what the show flies), which dips to 0 m where the samples stay 8 m apart, marks
    it, and the verdict reads FAIL."""
    from eospp.results.figures import plot_safety

    positions = np.array([[[0.0, 0.0], [8.0, 0.0]], [[8.0, 0.0], [0.0, 0.0]],
                          [[8.0, 4.0], [0.0, 4.0]]])
    report = safety_report(positions, 2.0)
    fig = plot_safety(report, "head on")
    assert fig.get_suptitle().startswith("Show safety: FAIL")
    distance = fig.axes[0]
    drawn = distance.lines[0].get_ydata()
    assert min(drawn) == 0.0 and list(drawn[:2]) == report["series"]["min_distance_over_step"]
    marked = [line for line in distance.lines if line.get_marker() == "v"]
    assert marked and list(marked[0].get_xydata()[0]) == [1.0, 0.0]  # at t = 1 s, 0 m
    assert "0.000 m at t = 1.00 s (UAV 0, 1)" in distance.get_title(loc="left")
    assert "BREAKS" in distance.get_title(loc="left")
    speed = fig.axes[1].get_title(loc="left")
    assert "horizontal speed 4.000 m/s at t = 0.00 s (UAV 0)" in speed
