"""The in-process network emulator: the `[comms]` model applied to every broadcast, drawn
from one `numpy.random.Generator`, so a seed gives the same deliveries every time.

A broadcast is a copy per UAV within range of the sender when it is sent (the others
never hear it: "out of range", no loss counted); each copy is lost with probability
`loss`, else it arrives `delay` + U(0, `jitter`) s after it left. Without `reorder` a
copy never overtakes an earlier one on the same link (it waits for it). The receiver
gets the copies whose arrival time has come, in the order they arrive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from eospp.comms.message import message_dtype
from eospp.comms.model import Comms

HISTOGRAM_BIN = 1e-3  # s: the delay and age percentiles are exact to this
HISTOGRAM_SPAN = 600.0  # s: longer ages count in the last bin


class Histogram:
    """Counts of durations (s) in `HISTOGRAM_BIN` bins, for percentiles of millions of
    samples in constant memory."""

    def __init__(self) -> None:
        self.counts = np.zeros(int(HISTOGRAM_SPAN / HISTOGRAM_BIN) + 1, dtype=np.int64)

    def add(self, seconds: np.ndarray) -> None:
        if len(seconds):
            bins = np.clip(np.round(np.asarray(seconds) / HISTOGRAM_BIN), 0,
                           len(self.counts) - 1).astype(np.intp)
            self.counts += np.bincount(bins, minlength=len(self.counts))

    @property
    def total(self) -> int:
        return int(self.counts.sum())

    def percentile(self, q: float) -> float | None:
        """s: the q-th percentile (0-100) to one bin, None without samples."""
        total = self.total
        if total == 0:
            return None
        rank = max(int(np.ceil(q / 100.0 * total)), 1)
        return float(np.searchsorted(np.cumsum(self.counts), rank) * HISTOGRAM_BIN)


@dataclass(frozen=True)
class NetworkStatistics:
    """What the network did over a flight."""

    sent: int  # broadcasts
    copies: int  # copies addressed to UAVs within range
    delivered: int  # copies that arrived
    dropped: int  # copies lost
    out_of_order: int  # copies that arrived after a newer one of the same link
    bytes_sent: int  # the broadcasts' bytes (one copy each: a radio sends it once)
    delay_ms_p50: float | None
    delay_ms_p99: float | None

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


class Network:
    """The emulated radio between `size` UAVs in a `dimension`-D workspace."""

    def __init__(self, comms: Comms, size: int, dimension: int,
                 rng: np.random.Generator) -> None:
        self.comms = comms
        self.size = size
        self.dtype = message_dtype(dimension)
        self.rng = rng
        self._last_arrival = np.full((size, size), -np.inf)  # (sender, receiver) s
        self._newest = np.full((size, size), -np.inf)  # (sender, receiver) s, stamp
        self._arrival = np.zeros(0)  # (P,) s, the pending copies
        self._receiver = np.zeros(0, dtype=np.intp)  # (P,)
        self._pending = np.zeros(0, dtype=self.dtype)  # (P,)
        self.delays = Histogram()
        self.sent = self.copies = self.delivered = self.dropped = self.out_of_order = 0

    def send(self, messages: np.ndarray, positions: np.ndarray,
             listening: np.ndarray) -> None:
        """Broadcast `messages` (K,), each from its sender at positions[sender] ((N, D) m,
        where every UAV is when they leave); only UAVs with `listening` ((N,) bool) hear."""
        if len(messages) == 0:
            return
        comms = self.comms
        senders = messages["sender"].astype(np.intp)
        self.sent += len(messages)
        if np.isinf(comms.range):
            k, r = np.nonzero(np.ones((len(messages), self.size), dtype=bool))
        else:
            heard = cKDTree(positions).query_ball_point(positions[senders], comms.range)
            k = np.repeat(np.arange(len(messages)), [len(h) for h in heard])
            r = np.fromiter((j for h in heard for j in h), dtype=np.intp, count=len(k))
        keep = (r != senders[k]) & listening[r]
        k, r = k[keep], r[keep]
        order = np.lexsort((r, k))  # one order for the draws, whatever the tree returned
        k, r = k[order], r[order]
        self.copies += len(k)
        lost = self.rng.random(len(k)) < comms.loss
        delay = comms.delay + comms.jitter * self.rng.random(len(k))
        self.dropped += int(lost.sum())
        k, r, delay = k[~lost], r[~lost], delay[~lost]
        arrival = messages["stamp"][k] + delay
        if not comms.reorder:  # FIFO per link: wait for the copy ahead (sent earlier)
            s = senders[k]
            for idx in np.argsort(messages["stamp"][k], kind="stable"):
                arrival[idx] = max(arrival[idx], self._last_arrival[s[idx], r[idx]])
                self._last_arrival[s[idx], r[idx]] = arrival[idx]
        self.delays.add(arrival - messages["stamp"][k])
        self._arrival = np.concatenate([self._arrival, arrival])
        self._receiver = np.concatenate([self._receiver, r])
        self._pending = np.concatenate([self._pending, messages[k]])

    def receive(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """The copies that have arrived by `now` (s): (R,) receivers and (R,) messages, in
        order of arrival (ties by sender, then sequence number)."""
        due = self._arrival <= now + 1e-12
        if not due.any():
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=self.dtype)
        idx = np.flatnonzero(due)
        msgs = self._pending[idx]
        idx = idx[np.lexsort((msgs["seq"], msgs["sender"], self._arrival[idx]))]
        receivers, msgs = self._receiver[idx], self._pending[idx]
        self._arrival, self._receiver = self._arrival[~due], self._receiver[~due]
        self._pending = self._pending[~due]
        self.delivered += len(idx)
        s = msgs["sender"].astype(np.intp)
        for m in range(len(idx)):  # a copy older than one the link already carried
            if msgs["stamp"][m] < self._newest[s[m], receivers[m]]:
                self.out_of_order += 1
            else:
                self._newest[s[m], receivers[m]] = msgs["stamp"][m]
        return receivers, msgs

    def statistics(self) -> NetworkStatistics:
        p50, p99 = self.delays.percentile(50), self.delays.percentile(99)
        return NetworkStatistics(
            sent=self.sent, copies=self.copies, delivered=self.delivered,
            dropped=self.dropped, out_of_order=self.out_of_order,
            bytes_sent=self.sent * self.dtype.itemsize,
            delay_ms_p50=None if p50 is None else p50 * 1000.0,
            delay_ms_p99=None if p99 is None else p99 * 1000.0)
