"""The show built-ins fly as a show team needs (counted budgets): take-off from a distinct
home on the ground each, every formation held still, the landing back on the homes, and
no show limit broken on the flown curves; `eospp run`'s show flags set the limits the
safety report checks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import eospp
from eospp import cli
from eospp.cli.run import show_limits
from eospp.results.export import read_skyc, show_safety
from eospp.scenario import builtin_scenario


@pytest.fixture(scope="module")
def takeoff_landing():
    sc = builtin_scenario("show-takeoff-landing")
    return sc, eospp.run(sc, "eospp", seed=0, budget=eospp.Budget(generations=2))


def test_show_takeoff_landing_flies_from_the_homes_through_three_holds_back_to_them(
        takeoff_landing) -> None:
    sc, result = takeoff_landing
    assert result.success and sc.size == 100 and sc.dimensions == 3
    homes = sc.start_positions()
    assert np.all(homes[:, 2] == 0.0) and len({tuple(h) for h in homes.tolist()}) == 100
    np.testing.assert_array_equal(result.positions[0], homes)  # first point: its own home
    last = result.positions[-1]
    gap = np.linalg.norm(last[:, None, :] - homes[None, :, :], axis=2)
    nearest = gap.argmin(axis=1)
    assert len(set(nearest.tolist())) == 100  # each lands on a home of its own
    assert gap.min(axis=1).max() <= sc.run.arrival_tolerance
    report = show_safety(result, show_limits(sc))
    assert report["limits"]["min_distance"] == 3.0
    assert report["ok"], report["failures"]
    assert all(c["violations"] == 0 for c in report["checks"].values())
    holds = report["holds"]
    assert [h["leg"] for h in holds["holds"]] == [1, 2, 3] and holds["ok"]
    assert max(h["max_drift"] for h in holds["holds"]) <= 0.05
    assert max(h["max_speed"] for h in holds["holds"]) <= 0.05


def test_every_export_ends_on_the_ground_at_each_drone_s_own_home(takeoff_landing,
                                                                 tmp_path: Path) -> None:
    """The flight ends within the arrival tolerance above the homes; what every format
    holds touches down on them (the touch-down, `results.touchdown`), within the show
    limits on the continuous curves: the files' first and last points are the homes
    within 1 mm (the Crazyflie polynomials', fitted within 2 cm in general, here too)."""
    from eospp.results.crazyflie import Pieces, evaluate, read_pieces
    from eospp.results.export import export_run, read_csv_dir, sample_show
    from eospp.results.skybrush import read_skybrush_csv
    from eospp.results.touchdown import show_flight

    sc, result = takeoff_landing
    homes = sc.start_positions()
    above = np.linalg.norm(result.positions[-1] - homes, axis=1)
    assert above.max() > 0.01  # the flight itself stops short of the ground
    limits = show_limits(sc)
    export_run(result, tmp_path, "csv,skyc,skybrush-csv,crazyflie", limits=limits)
    flight = show_flight(result, limits)
    assert flight.touchdown >= 1 and len(flight.legs) == len(flight.positions) - 1
    np.testing.assert_array_equal(flight.positions[-1], homes)
    csv = read_csv_dir(tmp_path / "csv").positions
    spec = read_skyc(tmp_path / "show.skyc")
    t_end = result.tau * (len(flight.positions) - 1)
    skyc = sample_show(spec, np.array([0.0, t_end]))
    zipped = read_skybrush_csv(tmp_path / "skybrush.zip").positions
    fit = json.loads((tmp_path / "crazyflie" / "fit.json").read_text())
    ends = []
    for drone in fit["drones"]:
        parts = [read_pieces(tmp_path / "crazyflie" / u["file"]) for u in drone["uploads"]]
        pieces = Pieces(np.concatenate([p.durations for p in parts]),
                        np.concatenate([p.coefficients for p in parts]))
        ends.append(evaluate(pieces, np.array([0.0, t_end]), float32=True))
    crazyflie = np.stack(ends, axis=1)
    for name, first, last, tol in [("csv", csv[0], csv[-1], 1e-3),
                                   ("skyc", skyc[0], skyc[-1], 1e-3),
                                   ("skybrush-csv", zipped[0], zipped[-1], 1e-3),
                                   ("crazyflie", crazyflie[0], crazyflie[-1], 1e-3)]:
        for end in (first, last):
            assert np.linalg.norm(end - homes, axis=1).max() <= tol, name
            assert np.abs(end[:, 2] - sc.floor).max() <= tol, name
    assert np.array_equal(csv[-1][:, 2], np.zeros(sc.size))  # z on the ground, written 0
    report = show_safety(result, limits)
    assert report["steps"] == result.steps + flight.touchdown
    assert report["touchdown_steps"] == flight.touchdown
    assert report["ok"], report["failures"]
    assert all(c["violations"] == 0 for c in report["checks"].values())


def test_every_drone_lands_on_the_home_it_took_off_from(takeoff_landing) -> None:
    """The landing on the homes is flown by index (each drone to its own take-off point),
    not assigned afresh from the last formation; a landing grid is assigned."""
    import dataclasses

    from eospp.scenario import Landing

    sc, result = takeoff_landing
    homes = sc.start_positions()
    np.testing.assert_array_equal(result.positions[0], homes)
    own = np.linalg.norm(result.positions[-1] - homes, axis=1)
    assert own.max() <= sc.run.arrival_tolerance  # drone i on home i
    legs = sc.fixed_legs()
    assert legs == (False,) * (len(legs) - 2) + (True, True)
    touchdown = int(np.flatnonzero(result.leg == result.leg.max())[-1])  # its last step
    first_row = sum(len(p) for p in sc.leg_positions()[:-1])  # of the touchdown's targets
    np.testing.assert_array_equal(result.assignment[touchdown],
                                  first_row + np.arange(sc.size))
    grid = dataclasses.replace(sc, show=dataclasses.replace(sc.show, landing=Landing(
        homes=False, rows=10, cols=10, spacing=7.0, center=(60.0, 60.0))))
    assert not any(grid.fixed_legs())


def test_the_show_flags_set_the_limits_the_safety_report_checks(tmp_path: Path,
                                                                capsys) -> None:
    out = tmp_path / "out"
    assert cli.main(["run", "--scenario", "show-takeoff-landing", "--generations", "1",
                     "--out", str(out), "--export", "skyc", "--min-distance", "3.5",
                     "--max-acceleration", "3"]) == 0
    capsys.readouterr()
    report = json.loads((out / "safety.json").read_text())
    assert json.loads((out / "metrics.json").read_text())["holds"] == report["holds"]
    assert report["limits"] == {"min_distance": 3.5, "max_horizontal_speed": 10.0,
                                "max_vertical_speed": 2.0, "max_acceleration": 3.0}
    assert not report["checks"]["min_distance"]["ok"]  # d_uav = 3.1 m flies closer than 3.5
    assert report["holds"]["ok"]
    spec = read_skyc(out / "show.skyc")
    assert spec["settings"]["validation"]["minDistance"] == 3.5
    homes = [d["settings"]["home"] for d in spec["swarm"]["drones"]]
    assert len({tuple(h) for h in homes}) == 100 and all(h[2] == 0.0 for h in homes)
    assert all(d["settings"]["trajectory"]["points"][0][1] == d["settings"]["home"]
               for d in spec["swarm"]["drones"])


@pytest.mark.parametrize(("args", "message"), [
    (["--scenario", "3d-calm", "--altitude", "5"], "--altitude: only for a 2D show"),
    (["--scenario", "calm", "--min-distance", "-1"], "--min-distance: must be a finite"),
    (["--scenario", "calm", "--start-time", "nan"], "--start-time: must be a finite"),
])
def test_a_bad_show_flag_is_one_line_and_exit_2(capsys, args: list[str],
                                                message: str) -> None:
    assert cli.main(["run", *args, "--generations", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_a_2d_show_altitude_from_the_command_line_is_the_height_exported(
        tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert cli.main(["run", "--scenario", "calm", "--generations", "1", "--out", str(out),
                     "--export", "csv", "--altitude", "7.5"]) == 0
    capsys.readouterr()
    row = (out / "csv" / "drone_000.csv").read_text().splitlines()[1]
    assert row.split(",")[3] == "7.5000"


def test_a_run_that_starts_stacked_in_the_air_fails_the_show_for_its_shared_homes() -> None:
    import dataclasses

    sc = builtin_scenario("3d-calm")  # a 3 x 3 x 3 block: 27 drones above 9 ground points
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1))
    report = show_safety(eospp.run(sc, "eospp", seed=0, budget=eospp.Budget(generations=1)))
    assert not report["ok"]
    assert "18 drone(s) share a home" in report["failures"][-1]


@pytest.mark.parametrize(("name", "size"), [("show-takeoff-landing", 100),
                                            ("show-1000-3d", 1000)])
def test_the_show_builtins_keep_the_show_limits_by_construction(name: str, size: int) -> None:
    """What lets a 3D show (no [dynamics] in 3D) keep its limits: its fastest level
    reversed within one step stays under max_acceleration, its climb under
    max_vertical_speed, d_uav is min_distance, and no formation is tight enough for the
    planner to spread it first; the slowest level reaches any point within the tolerance."""
    from scipy.spatial import cKDTree

    from eospp.planners.filling import tight_gap

    sc = builtin_scenario(name)
    show, lim = sc.show, sc.limits
    assert sc.size == size and sc.dimensions == 3
    assert 2.0 * lim.s_max / lim.tau <= show.max_acceleration
    assert lim.max_vertical_speed <= show.max_vertical_speed
    assert lim.s_max <= show.max_horizontal_speed and lim.d_uav >= show.min_distance
    assert lim.speed_levels[1] * lim.tau / 2.0 <= sc.run.arrival_tolerance
    homes = sc.start_positions()
    assert len({tuple(h) for h in homes.tolist()}) == size and np.all(homes[:, 2] == 0.0)
    for points in sc.leg_positions():
        gap, _ = cKDTree(points).query(points, k=2)
        assert gap[:, 1].min() >= tight_gap(lim.d_uav, 3)


def test_the_start_time_shifts_the_show_clock_of_the_exported_files(tmp_path: Path,
                                                                   capsys) -> None:
    out = tmp_path / "out"
    assert cli.main(["run", "--scenario", "calm", "--generations", "1", "--out", str(out),
                     "--export", "csv,skyc", "--start-time", "12.5"]) == 0
    capsys.readouterr()
    rows = (out / "csv" / "drone_000.csv").read_text().splitlines()
    assert rows[1].startswith("12.500000,") and rows[2].startswith("12.700000,")
    points = read_skyc(out / "show.skyc")["swarm"]["drones"][0]["settings"]["trajectory"]
    assert points["points"][0][0] == 12.5


def test_show_1000_3d_at_a_fiftieth_of_its_size_flies_homes_to_homes_within_the_limits(
        ) -> None:
    """show-1000-3d's settings (levels, tau, limits, workspace, the sphere) with 20 drones:
    a 4 x 5 home grid and block and carpet of 20 points, 7 m apart as in the full show."""
    import dataclasses

    from eospp.scenario import Formation, Takeoff

    full = builtin_scenario("show-1000-3d")
    sphere, block, carpet = full.waypoints
    small = dataclasses.replace(
        full,
        show=dataclasses.replace(full.show, takeoff=Takeoff(
            rows=4, cols=5, spacing=7.0, center=(150.0, 150.0), altitude=3.0)),
        start=Formation(kind="grid"),  # unused: a take-off grid is the start
        waypoints=(sphere,
                   dataclasses.replace(block, formation=dataclasses.replace(
                       block.formation, rows=2, cols=2, layers=5)),
                   dataclasses.replace(carpet, formation=dataclasses.replace(
                       carpet.formation, rows=4, cols=5))))
    from eospp.scenario.reader import check_scenario

    check_scenario(small)
    result = eospp.run(small, "eospp", seed=0, budget=eospp.Budget(generations=2))
    assert result.success and result.positions.shape[1] == 20
    homes = small.start_positions()
    np.testing.assert_array_equal(result.positions[0], homes)
    gap = np.linalg.norm(result.positions[-1][:, None, :] - homes[None, :, :], axis=2)
    assert len(set(gap.argmin(axis=1).tolist())) == 20
    assert gap.min(axis=1).max() <= small.run.arrival_tolerance
    report = show_safety(result, show_limits(small))
    assert report["ok"], report["failures"]
    assert report["holds"]["ok"] and len(report["holds"]["holds"]) == 3
