"""The run record round-trips: run -> write -> load gives back every field of the schema."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import eospp
from eospp.results.storage import load_result, write_run
from eospp.world.record import Kind, fields_of


@pytest.fixture(scope="module")
def result() -> eospp.RunResult:
    sc = eospp.builtin_scenario("obstacle-blocking")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=25))
    return eospp.run(sc, "eospp", seed=4, budget=eospp.Budget(generations=5))


THREE_D_FIELDS = {"elevations", "cylinder_centers", "cylinder_radii", "cylinder_z"}


@pytest.fixture(scope="module")
def result_3d() -> eospp.RunResult:
    """CAPT through 3d-city's buildings (it has no obstacle avoidance: it ends in one)."""
    return eospp.run(eospp.builtin_scenario("3d-city"), "capt", seed=1)


def _assert_same_record(back: eospp.RunResult, result: eospp.RunResult) -> None:
    for f in fields_of():
        got, want = getattr(back, f.name), getattr(result, f.name)
        if f.metadata["kind"] == Kind.SCALAR:
            assert got == want and type(got) is type(want), f.name
        elif want is None:  # an optional array this record does not hold
            assert got is None, f.name
        else:
            assert got.dtype == want.dtype and np.array_equal(got, want, equal_nan=True), f.name
    assert back.steps == result.steps and back.outcome == result.outcome


def test_run_write_load_gives_back_every_field(result, tmp_path) -> None:
    write_run(result, tmp_path, figures=False)
    _assert_same_record(load_result(tmp_path / "trajectory.npz"), result)


def test_a_2d_file_holds_no_3d_field(result, tmp_path) -> None:
    from eospp.results.storage import load_trajectory

    write_run(result, tmp_path, figures=False)
    keys = set(load_trajectory(tmp_path / "trajectory.npz"))
    assert not keys & THREE_D_FIELDS
    assert load_trajectory(tmp_path / "trajectory.npz")["positions"].shape[2] == 2


def test_a_3d_run_round_trips_with_its_cylinders_and_elevations(result_3d, tmp_path) -> None:
    from eospp.results.storage import load_trajectory

    write_run(result_3d, tmp_path, figures=False)
    arrays = load_trajectory(tmp_path / "trajectory.npz")
    t, n = result_3d.steps, 27
    assert arrays["positions"].shape == (t + 1, n, 3)
    assert arrays["wind"].shape == (t, 3) and arrays["bounds"].shape == (3, 2)
    assert arrays["target_points"].shape == (n, 3) and arrays["elevations"].shape == (t, n)
    assert arrays["cylinder_centers"].shape == (7, 2) and arrays["cylinder_z"].shape == (7, 2)
    assert np.abs(arrays["elevations"]).max() > 0.0  # CAPT climbs from z = 10 to 20
    _assert_same_record(load_result(tmp_path / "trajectory.npz"), result_3d)


def test_a_3d_file_with_a_2d_field_is_refused(result_3d, tmp_path) -> None:
    from eospp.results.storage import trajectory_arrays

    arrays = trajectory_arrays(result_3d)
    arrays["wind"] = arrays["wind"][:, :2]
    np.savez(tmp_path / "flat.npz", **arrays)
    with pytest.raises(ValueError, match="wind"):
        load_result(tmp_path / "flat.npz")


def test_metrics_json_holds_the_summary_of_the_same_record(result, tmp_path) -> None:
    summary = write_run(result, tmp_path, figures=False)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert on_disk["steps"] == result.steps
    assert on_disk["per_step"]["sum_distance"] == result.sum_distance.tolist()


def test_a_file_missing_a_field_is_refused_naming_it(result, tmp_path) -> None:
    from eospp.results.storage import trajectory_arrays

    arrays = trajectory_arrays(result)
    del arrays["levels"]
    np.savez(tmp_path / "broken.npz", **arrays)
    with pytest.raises(ValueError, match="levels"):
        load_result(tmp_path / "broken.npz")


def test_a_file_with_inconsistent_shapes_is_refused(result, tmp_path) -> None:
    from eospp.results.storage import trajectory_arrays

    arrays = trajectory_arrays(result)
    arrays["headings"] = arrays["headings"][:-1]
    np.savez(tmp_path / "short.npz", **arrays)
    with pytest.raises(ValueError, match="headings"):
        load_result(tmp_path / "short.npz")


def test_the_record_schema_says_which_fields_each_dimension_holds(result, result_3d) -> None:
    from eospp.world.record import foreign_fields

    assert set(foreign_fields(2)) == THREE_D_FIELDS | {"max_vertical_speed", "vertical_speeds"}
    assert foreign_fields(3) == ("altitude",)
    assert all(getattr(result, name) is None for name in foreign_fields(2))
    assert all(getattr(result_3d, name) is None for name in foreign_fields(3))
    assert result.altitude is not None and result_3d.cylinder_radii is not None


@pytest.mark.parametrize("name, value", [("cylinder_radii", np.zeros(0)),
                                         ("max_vertical_speed", 2.0),
                                         ("vertical_speeds", np.ones(9))])
def test_a_2d_file_with_a_3d_field_is_refused_naming_it(result, tmp_path, name,
                                                       value) -> None:
    from eospp.results.storage import trajectory_arrays

    arrays = trajectory_arrays(result)
    arrays[name] = np.asarray(value)
    np.savez(tmp_path / "mixed.npz", **arrays)
    with pytest.raises(ValueError, match=rf"a 2D record .* has {name}, of the other"):
        load_result(tmp_path / "mixed.npz")


def test_a_3d_file_with_an_altitude_or_without_cylinders_is_refused(result_3d,
                                                                    tmp_path) -> None:
    from eospp.results.storage import trajectory_arrays

    arrays = trajectory_arrays(result_3d)
    np.savez(tmp_path / "high.npz", **arrays, altitude=np.asarray(10.0))
    with pytest.raises(ValueError, match=r"a 3D record .* has altitude"):
        load_result(tmp_path / "high.npz")
    del arrays["cylinder_radii"]
    np.savez(tmp_path / "bare.npz", **arrays)
    with pytest.raises(ValueError, match="a 3D record has no cylinder_radii"):
        load_result(tmp_path / "bare.npz")
