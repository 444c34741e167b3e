"""The `[show]` table: take-off and landing flown as legs from distinct homes on the ground,
the show limits, and one-line errors naming the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eospp import cli
from eospp.scenario import ScenarioError, parse_scenario
from eospp.scenario.reader import MAX_UAVS, scenario_from_dict, scenario_tables

SHOW = """
name = "show"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
[[swarm.waypoints]]
kind = "grid"
rows = 2
cols = 2
spacing = 7.0
center = [20.0, 20.0, 10.0]
hold = 1.0
[show]
min_distance = 2.0
max_acceleration = 3.0
landing = "homes"
[show.takeoff]
rows = 2
cols = 2
spacing = 7.0
center = [20.0, 10.0]
altitude = 3.0
"""


def test_the_take_off_grid_is_the_start_and_the_legs_climb_fly_descend_and_land() -> None:
    sc = parse_scenario(SHOW)
    homes = sc.start_positions()
    assert homes.shape == (4, 3) and np.all(homes[:, 2] == 0.0)
    assert len({tuple(h) for h in homes.tolist()}) == 4  # a home each
    legs = sc.leg_positions()
    assert len(legs) == 4  # take-off, the formation, above the homes, on the homes
    lift = np.array([0.0, 0.0, 3.0])
    np.testing.assert_array_equal(legs[0], homes + lift)
    np.testing.assert_array_equal(legs[2], homes + lift)
    np.testing.assert_array_equal(legs[3], homes)
    assert sc.hold_steps() == (0, 5, 0, 0)
    assert sc.show.min_distance == 2.0 and sc.show.max_acceleration == 3.0
    assert sc.show.max_vertical_speed == 2.0  # the drone-show tools' default


def test_a_landing_grid_replaces_the_homes_and_the_show_survives_a_round_trip() -> None:
    text = SHOW.replace('landing = "homes"', "") + """
[show.landing]
rows = 1
cols = 4
spacing = 5.0
center = [20.0, 35.0]
"""
    sc = parse_scenario(text)
    np.testing.assert_allclose(sc.leg_positions()[-1][:, 1], 35.0)
    np.testing.assert_allclose(sc.leg_positions()[-1][:, 2], 0.0)
    again = scenario_from_dict(scenario_tables(sc))
    assert again.show == sc.show
    np.testing.assert_array_equal(again.start_positions(), sc.start_positions())
    sc.validate()  # a scenario built in code is held to the same rules


BAD = [
    (SHOW.replace("[show.takeoff]", "[show.takeoff]\nlayers = 2"),
     "show.takeoff.layers: unknown key"),
    (SHOW.replace("min_distance = 2.0", "min_distance = -1.0"), "show.min_distance: must be > 0"),
    (SHOW.replace("min_distance = 2.0", "altitude = 12.0"), "show.altitude: only in a 2D"),
    (SHOW.replace('landing = "homes"', 'landing = "home"'), "show.landing: must be one of homes"),
    (SHOW.replace("spacing = 7.0\ncenter = [20.0, 10.0]",
                  "spacing = 1.0\ncenter = [20.0, 10.0]"),
     "show.takeoff: points 0 and 1 are 1 m apart, closer than limits.d_uav"),
    (SHOW.replace("altitude = 3.0", "altitude = 30.0"),
     "show.takeoff.altitude: point 0 (16.5, 6.5, 30) lies outside workspace.bounds"),
    (SHOW.replace("rows = 2\ncols = 2\nspacing = 7.0\ncenter = [20.0, 10.0]",
                  "rows = 3\ncols = 2\nspacing = 7.0\ncenter = [20.0, 10.0]"),
     "swarm.waypoints[0]: has 4 points but show.takeoff has 6"),
    (SHOW.replace("[show]", '[swarm]\nstart = { kind = "grid", rows = 2, cols = 2, '
                  'spacing = 7.0, center = [20.0, 20.0, 5.0] }\n[show]'),
     "show.takeoff: give swarm.start or show.takeoff, not both"),
    (SHOW.replace("[show.takeoff]", "[show.landing]\nrows = 1\ncols = 3\nspacing = 5.0\n"
                  "center = [20.0, 35.0]\n[show.takeoff]").replace('landing = "homes"', ""),
     "show.landing: 3 landing points but show.takeoff has 4 homes"),
    (SHOW.replace("rows = 2\ncols = 2\nspacing = 7.0\ncenter = [20.0, 10.0]",
                  "rows = 100000\ncols = 100000\nspacing = 7.0\ncenter = [20.0, 10.0]"),
     f"show.takeoff: 10000000000 points, more than the {MAX_UAVS}"),
]


@pytest.mark.parametrize(("text", "message"), BAD,
                         ids=[f"{m.split(':')[0]}-{i}" for i, (_, m) in enumerate(BAD)])
def test_a_bad_show_table_is_one_line_naming_the_field_and_exit_2(
        tmp_path: Path, capsys, text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text)
    assert message in str(caught.value)
    path = tmp_path / "show.toml"
    path.write_text(text)
    assert cli.main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_take_off_and_landing_are_3d_only_and_a_landing_needs_a_take_off() -> None:
    flat = """
name = "flat"
[show]
altitude = 12.0
"""
    assert parse_scenario(flat).plant.altitude == 12.0  # a 2-D show's height, in the record
    with pytest.raises(ScenarioError, match=r"show\.takeoff: only in a 3D workspace"):
        parse_scenario(flat + "[show.takeoff]\nrows = 3\ncols = 3\nspacing = 2.0\n"
                              "center = [30.0, 30.0]\n")
    with pytest.raises(ScenarioError, match=r"show\.altitude: 12 m differs from plant\.altitude"):
        parse_scenario(flat + "[plant]\naltitude = 5.0\n")
    with pytest.raises(ScenarioError, match=r"show\.landing: needs show\.takeoff"):
        parse_scenario(SHOW.replace("[show.takeoff]", "[nothing]"))


@pytest.mark.parametrize(("change", "message"), [
    ({"min_distance": float("nan")}, "show.min_distance: must be finite, got nan"),
    ({"takeoff": "t"}, "show.takeoff: must be an eospp Takeoff, got str"),
    ({"landing": 3}, "show.landing: must be an eospp Landing, got int"),
])
def test_a_show_built_in_code_is_held_to_the_files_rules(change: dict, message: str) -> None:
    import dataclasses

    import eospp

    sc = parse_scenario(SHOW)
    bad = dataclasses.replace(sc, show=dataclasses.replace(sc.show, **change))
    with pytest.raises(ScenarioError) as caught:
        eospp.run(bad, "eospp", budget=eospp.Budget(generations=1))
    assert str(caught.value) == message
    with pytest.raises(ScenarioError, match=r"^show: must be an eospp ShowSettings, got str"):
        dataclasses.replace(sc, show="x").validate()
