"""Nine UAV processes and a world process over Zenoh on the loopback interface."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eospp import cli
from eospp.optimizers.budget import Budget
from eospp.scenario import load_scenario
from eospp.world import processes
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
    # the emulator first: it compiles the kernels into numba's disk cache, so nine agents
    # coming up together load them instead of compiling them each
    emulated = run(load_scenario(toml), "eospp-dec", seed=2, budget=Budget(generations=3))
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
    assert emulated.steps == flown.steps
    assert np.array_equal(emulated.positions, flown.positions)


class _Alive:
    """An agent process that has not exited."""

    def poll(self) -> None:
        return None


def _swarm_heard(ready: dict[int, set[int]]) -> Any:
    swarm = object.__new__(processes.AgentSwarm)  # the waiting alone: no session, no agents
    swarm.n, swarm.ready, swarm.lock = 3, ready, threading.Lock()
    swarm.agents = [_Alive() for _ in range(3)]
    return swarm


def test_the_flight_starts_only_once_every_agent_hears_every_other(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A word sent before two agents' sessions are linked is lost: an agent that is up but
    has not heard another's `ready` holds the start back."""
    monkeypatch.setattr(processes, "START_TIMEOUT", 0.3)
    with pytest.raises(RuntimeError, match="0 of 3 agents did not come up and 1 did not hear "
                                           "every other"):
        _swarm_heard({0: {1, 2}, 1: {0, 2}, 2: {0}}).prepare(None)
    with pytest.raises(RuntimeError, match="1 of 3 agents did not come up and 1 did not"):
        _swarm_heard({0: {1, 2}, 1: {0, 2}}).prepare(None)
    _swarm_heard({0: {1, 2}, 1: {0, 2}, 2: {0, 1}}).prepare(None)  # returns at once
