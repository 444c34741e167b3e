"""`eospp run --decentralised --comms PRESET`: the comms object in --json and metrics.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eospp import cli
from eospp.results.storage import load_result


def test_a_decentralised_run_reports_its_network(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    toml = tmp_path / "pair.toml"
    toml.write_text('name = "pair"\n[swarm]\n'
                    'start = { kind = "points", points = [[10.0, 30.0], [50.0, 30.0]] }\n'
                    'target = { kind = "points", points = [[50.0, 30.0], [10.0, 30.0]] }\n'
                    'assignment = "fixed"\n[run]\nmax_steps = 15\n')
    out = tmp_path / "out"
    assert cli.main(["run", str(toml), "--decentralised", "--comms", "lossy",
                     "--generations", "2", "--json", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["planner"] == "eospp-dec"
    comms = summary["comms"]
    assert comms["config"]["loss"] == 0.3 and comms["sent"] == 2 * 15
    assert comms["delivered"] + comms["dropped"] <= comms["copies"]
    for key in ("age_ms_p50", "age_ms_p99", "delay_ms_p50", "agent_plan_ms_p99",
                "messages_per_uav_s", "bytes_per_uav_s"):
        assert key in comms
    assert json.loads((out / "metrics.json").read_text())["comms"] == comms
    assert json.loads(load_result(out / "trajectory.npz").comms) == comms


def test_decentralised_flies_only_the_eospp_planner(capsys: pytest.CaptureFixture) -> None:
    assert cli.main(["run", "--scenario", "calm", "--decentralised", "--planner", "capt",
                     "--generations", "1"]) == 2
    assert "--decentralised" in capsys.readouterr().err
    assert cli.main(["run", "--scenario", "calm", "--comms", "5g"]) == 2
    assert "choose from 'ideal', 'wifi', 'lossy'" in capsys.readouterr().err
