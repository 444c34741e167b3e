"""The network emulator delivers what its `[comms]` model says, the same for a seed."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.comms.message import decode, encode, message_dtype
from eospp.comms.model import UNHEARD, Comms, comms_preset
from eospp.comms.network import HISTOGRAM_BIN, Histogram, Network

N = 40


def _fly(comms: Comms, seed: int, rounds: int = 60) -> tuple[Network, list, np.ndarray]:
    """Every UAV of a random field broadcasts once a round (0.2 s apart); returns the
    network, what arrived each round and the positions."""
    place = np.random.default_rng(1)
    positions = place.uniform(0.0, 40.0, size=(N, 2))
    net = Network(comms, N, 2, np.random.default_rng(seed))
    got = []
    for k in range(rounds):
        msgs = np.zeros(N, dtype=message_dtype(2))
        msgs["sender"] = np.arange(N)
        msgs["seq"] = k
        msgs["stamp"] = 0.2 * k
        msgs["position"] = positions
        net.send(msgs, positions, np.ones(N, dtype=bool))
        got.append(net.receive(0.2 * k + 0.2 - 1e-9))
    return net, got, positions


def test_losses_delays_and_range_match_the_configuration() -> None:
    comms = Comms(range=15.0, delay=0.1, jitter=0.2, loss=0.3, reorder=True)
    net, got, positions = _fly(comms, seed=5)
    stats = net.statistics()
    assert stats.sent == 60 * N
    dist = np.linalg.norm(positions[:, None] - positions[None], axis=2)
    in_range = int(((dist <= 15.0) & ~np.eye(N, dtype=bool)).sum())
    assert stats.copies == 60 * in_range  # every UAV within range, the sender excluded
    assert stats.dropped / stats.copies == pytest.approx(0.3, abs=0.015)
    receivers = np.concatenate([r for r, _ in got])
    msgs = np.concatenate([m for _, m in got])
    assert (dist[msgs["sender"], receivers] <= 15.0).all()
    assert (msgs["sender"] != receivers).all()
    # what has not yet arrived (delays past the last round) is still pending
    assert stats.delivered + stats.dropped + len(net._arrival) == stats.copies
    delays = np.asarray(stats.delay_ms_p50) / 1000.0
    assert delays == pytest.approx(0.2, abs=0.01)  # the median of U(0.1, 0.3)
    assert 0.29 <= stats.delay_ms_p99 / 1000.0 <= 0.3 + HISTOGRAM_BIN


def test_a_copy_never_arrives_before_its_delay_and_at_most_jitter_after() -> None:
    comms = Comms(delay=0.05, jitter=0.1)
    net = Network(comms, 3, 2, np.random.default_rng(0))
    msgs = np.zeros(3, dtype=message_dtype(2))
    msgs["sender"] = [0, 1, 2]
    net.send(msgs, np.zeros((3, 2)), np.ones(3, dtype=bool))
    assert len(net.receive(0.05 - 1e-6)[0]) == 0
    assert len(net.receive(0.15 + 1e-9)[0]) == 6


def test_the_same_seed_delivers_the_same_copies() -> None:
    comms = comms_preset("lossy")
    _, a, _ = _fly(comms, seed=3, rounds=20)
    _, b, _ = _fly(comms, seed=3, rounds=20)
    _, c, _ = _fly(comms, seed=4, rounds=20)
    flat = [(r.tolist(), m.tobytes()) for r, m in a]
    assert flat == [(r.tolist(), m.tobytes()) for r, m in b]
    assert flat != [(r.tolist(), m.tobytes()) for r, m in c]


def test_without_reordering_a_link_delivers_in_the_order_sent() -> None:
    jittery = {"delay": 0.0, "jitter": 0.5}  # a jitter far above the 0.2 s between sends
    net, got, _ = _fly(Comms(**jittery), seed=2, rounds=40)
    receivers = np.concatenate([r for r, _ in got])
    msgs = np.concatenate([m for _, m in got])
    for s, r in ((0, 1), (5, 7)):
        seq = msgs["seq"][(msgs["sender"] == s) & (receivers == r)].astype(int)
        assert len(seq) > 10 and (np.diff(seq) > 0).all()
    assert net.statistics().out_of_order == 0
    net, _, _ = _fly(Comms(**jittery, reorder=True), seed=2, rounds=40)
    assert net.statistics().out_of_order > 0


def test_the_histogram_percentiles_match_numpy_to_a_bin() -> None:
    samples = np.random.default_rng(0).exponential(0.1, size=10_000)
    h = Histogram()
    h.add(samples)
    for q in (50, 99):
        assert h.percentile(q) == pytest.approx(np.percentile(samples, q), abs=HISTOGRAM_BIN)
    assert Histogram().percentile(50) is None


def test_a_message_reads_back_from_its_bytes() -> None:
    msgs = np.zeros(2, dtype=message_dtype(2))
    msgs["sender"] = [3, 4]
    msgs["position"] = [[1.0, 2.0], [3.0, 4.0]]
    back = decode(encode(msgs), 2)
    assert back.tobytes() == msgs.tobytes()
    assert message_dtype(2).itemsize == 140  # with the promise's bound (f8)
    with pytest.raises(ValueError, match="whole number"):
        decode(encode(msgs)[:-1], 2)


def test_a_link_within_range_is_never_silent_longer_than_the_derived_forget() -> None:
    # `Comms.silence` without `forget`: a link loses that long's broadcasts in a row with
    # probability at most UNHEARD; 600 rounds of every link of the field, 30 % lost
    comms = Comms(range=15.0, delay=0.1, jitter=0.2, loss=0.3, reorder=True)
    silence = comms.silence(0.2)
    assert comms.loss ** 12 <= UNHEARD < comms.loss ** 11  # 12 broadcasts may be lost
    assert silence == pytest.approx(14 * 0.2 + 0.3)
    _, got, positions = _fly(comms, seed=5, rounds=600)
    dist = np.linalg.norm(positions[:, None] - positions[None], axis=2)
    within = (dist <= 15.0) & ~np.eye(N, dtype=bool)
    newest = np.zeros((N, N))  # (sender, receiver): the stamp of the newest copy heard
    longest = 0.0
    for k, (receivers, msgs) in enumerate(got):
        np.maximum.at(newest, (msgs["sender"].astype(np.intp), receivers), msgs["stamp"])
        longest = max(longest, float((0.2 * k + 0.2 - newest)[within].max()))
    assert 1.0 < longest <= silence  # some links went unheard for several broadcasts


def test_without_a_range_no_neighbour_is_forgotten_and_an_explicit_forget_is_kept() -> None:
    assert Comms().silence(0.2) == np.inf
    assert comms_preset("lossy").silence(0.2) == 2.0
    assert Comms(range=50.0, rate=10.0, loss=0.05, delay=0.02, jitter=0.03).silence(0.2) \
        == pytest.approx(7 * 0.1 + 0.05)  # 0.05^5 <= UNHEARD: 5 may be lost
    with pytest.raises(ValueError, match=r"comms\.forget: must be finite"):
        Comms(range=15.0, forget=np.inf)
