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


def test_run_write_load_gives_back_every_field(result, tmp_path) -> None:
    write_run(result, tmp_path, figures=False)
    back = load_result(tmp_path / "trajectory.npz")
    for f in fields_of():
        got, want = getattr(back, f.name), getattr(result, f.name)
        if f.metadata["kind"] == Kind.SCALAR:
            assert got == want and type(got) is type(want), f.name
        elif want is None:  # an optional array this record does not hold
            assert got is None, f.name
        else:
            assert got.dtype == want.dtype and np.array_equal(got, want, equal_nan=True), f.name
    assert back.steps == result.steps and back.outcome == result.outcome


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
