"""Decentralised re-assignment: two neighbours exchange targets by a two-phase handshake
over the lossy network, so that no lost, late or re-ordered message ever leaves two UAVs
with one target or one with none once the exchange is over.

Every UAV holds its own target (its belief; at the start and after each re-assignment by
the world, the world's). Each broadcast carries one swap word (`Kind`, peer, number,
expiry, wanted target) besides the sender's target:

1. **Propose.** An idle UAV A that has not swapped yet picks the neighbour B of higher id
   (heard within `forget`, not refused before) whose exchange shortens the longer of
   their two straight ways the most, by more than the hysteresis, and says PROPOSE(B, n,
   expiry, T_B) in every broadcast: "take my target (the message's `target`) for yours,
   T_B, if you hear this by `expiry`". A keeps its target meanwhile.
2. **Accept.** B, idle, not swapped, still holding T_B and finding the exchange worth it
   by its own view, hears it by the expiry: it takes A's target at once and says
   ACCEPT(A, n) in every broadcast until it hears A hold T_B. Otherwise an idle B says
   REJECT(A, n), and never takes that proposal afterwards (A, hearing the refusal, is
   idle again: a copy of the same proposal arriving late or re-ordered must not bind
   B alone); a busy one, or one that hears it after the expiry, says nothing of it.
3. **Complete.** A, hearing ACCEPT(A, n), takes T_B. Hearing REJECT(A, n), or any word of
   B's stamped after the expiry that is not ACCEPT(A, n), A knows B never took its
   target (B takes it only by the expiry, and then says ACCEPT in every word until A has
   switched), and is idle again; after a REJECT it never asks B again for this target
   set, after an expiry it may.

Between B's acceptance and A's completion both fly to A's old target (B's old one has
none); as long as the two can hear each other, B's repeated ACCEPT reaches A and the
exchange completes; no UAV ever holds a target that another also holds once its exchange
is over, and a UAV is in at most one exchange at a time. Proposals go from lower to higher
id only, so two proposals never wait on each other. A UAV swaps at most once per target
set (the default planner's rule too), so exchanges never oscillate.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

EXPIRY = 1.0  # s a proposal stays open: five broadcasts at one a step, so one gets
# through 30 % loss and 0.3 s of delay with probability 1 - 0.3^4 (the last may be late)
HYSTERESIS_STEPS = 2.0  # an exchange must shorten the longer way by this many s_max τ (the
# default planner's swap_hysteresis_steps)


class Kind(IntEnum):
    """What a message's swap word says."""

    NONE = 0
    PROPOSE = 1
    ACCEPT = 2
    REJECT = 3


class State(IntEnum):
    """Where a UAV is in an exchange."""

    IDLE = 0
    PROPOSING = 1  # waiting for its peer's answer
    ACCEPTED = 2  # took its proposer's target, waiting to hear it take its old one


class SwapProtocol:
    """The exchange state of `size` UAVs in a `dimension`-D workspace."""

    def __init__(self, size: int, dimension: int, hysteresis: float) -> None:
        self.hysteresis = hysteresis  # m
        self.target = np.zeros((size, dimension))  # (N, D) m, each UAV's own target
        self.state = np.zeros(size, dtype=np.int64)  # (N,) State
        self.peer = np.full(size, -1, dtype=np.int64)  # (N,) the exchange's other UAV
        self.number = np.zeros(size, dtype=np.int64)  # (N,) the exchange's number
        self.expiry = np.zeros(size)  # (N,) s, a proposal's
        self.want = np.zeros((size, dimension))  # (N, D) m: PROPOSING: the peer's target
        # asked for; ACCEPTED: its own old target, which the proposer takes
        self.word = np.zeros(size, dtype=np.int64)  # (N,) Kind said in its broadcasts
        self.swapped = np.zeros(size, dtype=bool)  # (N,) it swapped for this target set
        self.refused = np.zeros((size, size), dtype=bool)  # (A, B): B refused A
        self.declined = np.full((size, size), -1, dtype=np.int64)  # (B, A): the number of
        # A's last proposal B refused (−1: none)
        self.heard_target = np.zeros((size, size, dimension))  # (receiver, sender, D) m
        self.swaps = 0  # exchanges completed (counted by their proposers)

    def reset(self, ids: np.ndarray, targets: np.ndarray) -> None:
        """A new target set from the world ((J,) ids, (J, D) m): every exchange ends."""
        self.target[ids] = targets
        self.state[:] = State.IDLE
        self.word[:] = Kind.NONE
        self.peer[:] = -1
        self.swapped[:] = False
        self.refused[:] = False
        self.declined[:] = -1
        self.heard_target[:] = 0.0
        self.heard_target[:, ids] = targets

    def receive(self, receivers: np.ndarray, msgs: np.ndarray, now: float,
                positions: np.ndarray) -> None:
        """Take in delivered messages ((R,) receivers, (R,) messages), in their order, at
        `now` (s); positions: (N, D) m, where each UAV is (it knows itself exactly)."""
        if len(msgs) == 0:
            return
        senders = msgs["sender"].astype(np.intp)
        self.heard_target[receivers, senders] = msgs["target"]  # the last wins: arrival
        # order, stale ones too (a stale target only makes a proposal B refuses)
        engaged = (self.state[receivers] != State.IDLE) & (self.peer[receivers] == senders)
        asked = (msgs["swap"] == Kind.PROPOSE) & (msgs["peer"] == receivers)
        pick = np.flatnonzero(engaged | asked)  # the rest say nothing to their receiver
        for r, m in zip(receivers[pick].tolist(), msgs[pick], strict=True):
            s = int(m["sender"])
            to_me = int(m["peer"]) == r
            kind, n = int(m["swap"]), int(m["number"])
            if self.state[r] == State.PROPOSING and self.peer[r] == s:
                if to_me and n == self.number[r] and kind == Kind.ACCEPT:
                    self.target[r] = self.want[r]
                    self._done(r)
                    self.swaps += 1
                elif to_me and n == self.number[r] and kind == Kind.REJECT:
                    self.refused[r, s] = True
                    self._idle(r)
                elif m["stamp"] > self.expiry[r] + 1e-9:  # B never took it: ask again
                    self._idle(r)
            elif self.state[r] == State.ACCEPTED and self.peer[r] == s:
                if np.array_equal(m["target"], self.want[r]):
                    self._done(r)
            elif (kind == Kind.PROPOSE and to_me and self.state[r] == State.IDLE
                  and now <= m["expiry"] + 1e-9):  # a late proposal is not answered
                if (not self.swapped[r] and n > self.declined[r, s]
                        and np.array_equal(m["want"], self.target[r])
                        and self._worth(m["position"], m["target"], positions[r],
                                        self.target[r])):
                    self.state[r], self.peer[r], self.number[r] = State.ACCEPTED, s, n
                    self.want[r] = self.target[r]
                    self.target[r] = m["target"]
                    self.word[r] = Kind.ACCEPT
                else:
                    self.peer[r], self.number[r], self.word[r] = s, n, Kind.REJECT
                    self.declined[r, s] = max(self.declined[r, s], n)

    def propose(self, ids: np.ndarray, positions: np.ndarray, known: np.ndarray,
                heard: np.ndarray, now: float) -> None:
        """Every idle UAV of `ids` ((J,), at (J, D) m) that has not swapped proposes to its
        best neighbour of higher id, if one is worth it. known: (J, J, D) m, where each
        knows each other to be; heard: (J, J) bool, each heard the other within forget."""
        free = (self.state[ids] == State.IDLE) & ~self.swapped[ids]
        for a in np.flatnonzero(free):
            me = int(ids[a])
            others = (ids > me) & heard[a] & ~self.refused[me, ids]
            if not others.any():
                continue
            b = np.flatnonzero(others)
            theirs = self.heard_target[me, ids[b]]  # (B, D) m
            now_long = np.maximum(np.linalg.norm(self.target[me] - positions[a]),
                                  np.linalg.norm(theirs - known[a, b], axis=1))
            then_long = np.maximum(np.linalg.norm(theirs - positions[a], axis=1),
                                   np.linalg.norm(self.target[me] - known[a, b], axis=1))
            gain = now_long - then_long
            best = int(np.argmax(gain))
            if gain[best] > self.hysteresis:
                peer = int(ids[b[best]])
                self.state[me], self.peer[me] = State.PROPOSING, peer
                self.number[me] += 1
                self.expiry[me] = now + EXPIRY
                self.want[me] = theirs[best]
                self.word[me] = Kind.PROPOSE

    def words(self, ids: np.ndarray, msgs: np.ndarray) -> None:
        """Fill the swap words of the messages of `ids` ((K,), `msgs` (K,))."""
        msgs["swap"] = self.word[ids]
        msgs["peer"] = self.peer[ids]
        msgs["number"] = self.number[ids]
        msgs["expiry"] = self.expiry[ids]
        msgs["want"] = self.want[ids]

    def _worth(self, p_a: np.ndarray, t_a: np.ndarray, p_b: np.ndarray,
               t_b: np.ndarray) -> bool:
        before = max(np.linalg.norm(t_a - p_a), np.linalg.norm(t_b - p_b))
        after = max(np.linalg.norm(t_b - p_a), np.linalg.norm(t_a - p_b))
        return bool(before - after > self.hysteresis)

    def _idle(self, u: int) -> None:
        self.state[u], self.word[u], self.peer[u] = State.IDLE, Kind.NONE, -1

    def _done(self, u: int) -> None:
        self._idle(u)
        self.swapped[u] = True
