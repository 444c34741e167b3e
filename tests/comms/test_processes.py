"""Nine UAV processes and a world process over Zenoh on the loopback interface."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eospp import cli
from eospp.optimizers.budget import Budget
from eospp.scenario import load_scenario
from eospp.world.loop import run

NINE = """
name = "nine"
[swarm]
start = { kind = "grid", rows = 3, cols = 3, spacing = 4.0, center = [20.0, 30.0] }
target = { kind = "grid", rows = 3, cols = 3, spacing = 4.0, center = [26.0, 30.0] }
[run]
max_steps = 60
"""


def test_nine_processes_fly_the_emulators_trajectories(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    """Every message of a step arrives before the next (loopback), so the agents know what
    the ideal emulated network tells them, and fly the same trajectories bit for bit."""
    try:
        import zenoh  # noqa: F401
    except ImportError:
        pytest.skip('zenoh cannot be imported: pip install "eospp[comms]" to run the '
                    "decentralised flight over real processes")
    toml = tmp_path / "nine.toml"
    toml.write_text(NINE)
    out = tmp_path / "out"
    assert cli.main(["fly", str(toml), "--processes", "--generations", "3", "--seed", "2",
                     "--json", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["success"] and summary["safety_violations"] == 0
    comms = summary["comms"]
    assert comms["transport"] == "zenoh" and comms["processes"] == 9
    assert comms["agents_reporting"] == 9 and comms["late_controls"] == 0
    assert comms["delivered"] > 0 and comms["latency_ms_p99"] is not None
    from eospp.results.storage import load_result

    flown = load_result(out / "trajectory.npz")
    emulated = run(load_scenario(toml), "eospp-dec", seed=2, budget=Budget(generations=3))
    assert emulated.steps == flown.steps
    assert np.array_equal(emulated.positions, flown.positions)
