"""The target exchange between neighbours: over a lossy, late, re-ordering network a lost
message never leaves two UAVs with one target, or one with none, once their exchange is
over; and the exchange is made when it pays."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from eospp.comms.message import message_dtype
from eospp.comms.model import Comms, comms_preset
from eospp.comms.network import Network
from eospp.comms.swap import Kind, State, SwapProtocol
from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario
from eospp.world.loop import run

TAU = 0.2  # s
IDS = np.array([0, 1])
START = np.array([[0.0, 0.0], [18.0, 0.0]])  # m
TARGETS = np.array([[20.0, 0.0], [2.0, 0.0]])  # m: crossed, an exchange saves 18 m each


def _exchange(comms: Comms, seed: int, steps: int, stop_sending_at: int | None = None,
              wobble: bool = False
              ) -> tuple[SwapProtocol, list[np.ndarray], list[np.ndarray]]:
    """Two UAVs standing still run the protocol for `steps` steps over `comms`; returns
    the protocol and, per step, their targets and states (after hearing and proposing).
    wobble: UAV 0 is on its target every other step, where the exchange does not pay, so
    the copies of one proposal say different things."""
    swap = SwapProtocol(2, 2, hysteresis=0.8)
    swap.reset(IDS, TARGETS)
    network = Network(comms, 2, 2, np.random.default_rng(seed))
    targets, states = [], []
    for k in range(steps):
        now = k * TAU
        where = START.copy()
        if wobble and k % 2:
            where[0] = TARGETS[0]
        swap.receive(*network.receive(now), now, where)
        heard = np.ones((2, 2), dtype=bool) & ~np.eye(2, dtype=bool)
        swap.propose(IDS, where, np.broadcast_to(where, (2, 2, 2)), heard, now)
        targets.append(swap.target.copy())
        states.append(swap.state.copy())
        if stop_sending_at is not None and k >= stop_sending_at:
            continue
        msgs = np.zeros(2, dtype=message_dtype(2))
        msgs["sender"], msgs["stamp"], msgs["position"] = IDS, now, where
        msgs["target"] = swap.target
        swap.words(IDS, msgs)
        network.send(msgs, where, np.ones(2, dtype=bool))
    return swap, targets, states


def _one_each(targets: np.ndarray) -> bool:
    return sorted(map(tuple, targets)) == sorted(map(tuple, TARGETS))


@pytest.mark.parametrize("loss", [0.0, 0.3, 0.6])
def test_a_lost_message_never_leaves_two_uavs_with_one_target(loss: float) -> None:
    """60 networks each: whenever neither UAV is in an exchange their targets are one each
    of the two, and the exchange ends with both swapped within 60 steps."""
    comms = Comms(delay=0.1, jitter=0.4, loss=loss, reorder=True)
    completed = 0
    for seed in range(60):
        swap, targets, states = _exchange(comms, seed, steps=60)
        for t, s in zip(targets, states, strict=True):
            if (s == State.IDLE).all():
                assert _one_each(t), (seed, t)
        if swap.swapped.all():
            completed += 1
            assert np.array_equal(swap.target, TARGETS[::-1])
        assert swap.swaps == int(swap.swapped.all())
    assert completed == 60


def test_an_exchange_cut_off_mid_way_holds_no_target_twice_once_idle() -> None:
    """The radio goes silent at every step of an exchange in turn: a UAV left waiting
    stays in its exchange (it cannot know), and any UAV that is idle again holds a target
    no idle UAV holds."""
    for cut in range(0, 12):
        for seed in range(5):
            _, targets, states = _exchange(comms_preset("lossy"), seed, steps=40,
                                           stop_sending_at=cut)
            t, s = targets[-1], states[-1]
            idle = s == State.IDLE
            if idle.all():
                assert _one_each(t)
            assert all(tuple(t[i]) in set(map(tuple, TARGETS)) for i in range(2))


def test_no_exchange_that_does_not_pay() -> None:
    swap = SwapProtocol(2, 2, hysteresis=0.8)
    swap.reset(IDS, TARGETS[::-1])  # already the short ways
    swap.propose(IDS, START, np.broadcast_to(START, (2, 2, 2)),
                 ~np.eye(2, dtype=bool), 0.0)
    assert (swap.state == State.IDLE).all()


def test_eospp_dec_exchanges_targets_in_flight() -> None:
    """Run 2 of the lossy crossing sweep (child 2 of SeedSequence(0)): the obstacle splits
    the swarm, two pairs exchange targets on the way, the world's assignment follows, and
    every UAV ends on a target of its own."""
    base = builtin_scenario("crossing")
    scenario = dataclasses.replace(base, comms=comms_preset("lossy"))
    result = run(scenario, "eospp-dec", seed=8226343694796210948,
                 budget=Budget(generations=10))
    stats = json.loads(result.comms)
    assert result.success and stats["swaps"] >= 1
    assert (result.assignment[-1] != result.assignment[0]).sum() >= 2
    assert len(np.unique(result.assignment[-1])) == len(result.assignment[-1])
    final = result.target_points[result.assignment[-1]]
    assert (np.linalg.norm(result.positions[-1] - final, axis=1)
            <= scenario.run.arrival_tolerance + 1e-9).all()


def test_the_lossy_crossing_run_that_timed_out_arrives() -> None:
    """Run 20 of the lossy crossing sweep (child 20 of SeedSequence(0)): UAV 3 refused UAV
    0's proposal and took it from a later copy, so both flew to UAV 0's target and the
    run timed out at 500 steps; it now arrives well within 200."""
    base = builtin_scenario("crossing")
    scenario = dataclasses.replace(base, comms=comms_preset("lossy"),
                                   run=dataclasses.replace(base.run, max_steps=200))
    result = run(scenario, "eospp-dec", seed=7515880314730834522,
                 budget=Budget(generations=10))
    assert result.success, result.outcome
    assert len(np.unique(result.assignment[-1])) == len(result.assignment[-1])


def test_no_exchange_under_a_fixed_assignment() -> None:
    base = builtin_scenario("swap")
    scenario = dataclasses.replace(base, comms=comms_preset("ideal"),
                                   run=dataclasses.replace(base.run, max_steps=5))
    result = run(scenario, "eospp-dec", seed=0, budget=Budget(generations=2))
    assert json.loads(result.comms)["swaps"] is None


def test_an_exchange_whose_worth_changes_between_copies_ends_one_target_each() -> None:
    """60 networks of the lossy preset's delay, loss and re-ordering (the UAVs 18 m
    apart, beyond its range), UAV 0 on its target every other step (B refuses the copies
    sent from there, and would take the others): after 60 steps neither waits in an
    exchange and they hold one target each."""
    comms = Comms(delay=0.1, jitter=0.2, loss=0.3, reorder=True)
    for seed in range(60):
        _, targets, states = _exchange(comms, seed, steps=60, wobble=True)
        assert (states[-1] == State.IDLE).all(), seed
        assert _one_each(targets[-1]), seed


def test_a_proposal_refused_is_never_taken_from_a_later_copy() -> None:
    """B refuses A's proposal on one copy (its way would grow) and a later copy of the
    same proposal, re-ordered or repeated, would pay: B keeps its target and says REJECT,
    so A, idle on the refusal, and B never hold one target together (lossy crossing run
    20 of the goal sweep: UAV 3 took UAV 0's target after refusing it, and hovered
    beside it for 440 steps)."""
    swap = SwapProtocol(2, 2, hysteresis=0.8)
    swap.reset(IDS, TARGETS)
    swap.propose(IDS, START, np.broadcast_to(START, (2, 2, 2)), ~np.eye(2, dtype=bool), 0.0)
    assert swap.state[0] == State.PROPOSING
    copies = np.zeros(2, dtype=message_dtype(2))
    copies["sender"], copies["stamp"], copies["target"] = 0, [0.0, 0.2], TARGETS[0]
    copies["position"] = [TARGETS[0], START[0]]  # A on its target: no gain; A at home
    swap.words(np.array([0, 0]), copies)
    swap.receive(np.array([1]), copies[:1], 0.3, START)
    assert swap.word[1] == Kind.REJECT and swap.state[1] == State.IDLE
    swap.receive(np.array([1]), copies[1:], 0.4, START)
    assert swap.state[1] == State.IDLE and swap.word[1] == Kind.REJECT
    assert np.array_equal(swap.target[1], TARGETS[1])
    answer = np.zeros(1, dtype=message_dtype(2))
    answer["sender"], answer["stamp"], answer["target"] = 1, 0.4, swap.target[1]
    swap.words(np.array([1]), answer)
    swap.receive(np.array([0]), answer, 0.6, START)
    assert (swap.state == State.IDLE).all() and _one_each(swap.target)
