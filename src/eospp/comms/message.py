"""What a UAV broadcasts: one fixed-size record, the same in the emulator and on the wire.

Each message says who sent it, which one it is (a sequence number per sender) and when
(its time stamp, s of flight time), where the sender is then, the velocity it flies the
rest of its planning step with, where that step ends (`next`, reached at `until`) and the
target it flies to, and its promise for the step after `until` (`eospp.comms.promise`);
between processes, also the sender's wall clock as it left; and its
word in a target exchange (`eospp.comms.swap`).
`encode` and `decode` are the wire format (little-endian, no padding).
"""

from __future__ import annotations

import numpy as np


def message_dtype(dimension: int) -> np.dtype:
    """The record of one message in a `dimension`-D (2 or 3) workspace."""
    vector = ("<f8", (dimension,))
    return np.dtype([("sender", "<i4"), ("seq", "<u4"), ("stamp", "<f8"),
                     ("position", vector),  # m, at `stamp`
                     ("velocity", vector),  # m/s, commanded until `until`
                     ("next", vector),  # m, the planned position at `until`
                     ("until", "<f8"),  # s, the end of the sender's planning step
                     ("target", vector),  # m, the sender's assigned target
                     ("wall", "<f8"),  # s, the sender's clock (time.time) as it left, for
                     # the one-way latency between processes (0 in the emulator)
                     # its swap word (eospp.comms.swap): what it says, to whom, the
                     # exchange's number, a proposal's expiry (s) and the target it wants
                     ("swap", "<i4"), ("peer", "<i4"), ("number", "<u4"),
                     ("expiry", "<f8"), ("want", vector),
                     ("bound", "<f8")])  # m/s, its promise for the step after `until`:
    # the velocity then lies within `bound` of bound · velocity / |velocity|
    # (eospp.comms.promise); 0: none


def encode(messages: np.ndarray) -> bytes:
    """The bytes of an array of messages (`message_dtype`)."""
    return np.ascontiguousarray(messages).tobytes()


def decode(data: bytes, dimension: int) -> np.ndarray:
    """The messages in `data` (ValueError when it is not a whole number of them)."""
    dtype = message_dtype(dimension)
    if len(data) % dtype.itemsize:
        raise ValueError(f"message: {len(data)} bytes is not a whole number of "
                         f"{dtype.itemsize}-byte messages")
    return np.frombuffer(data, dtype=dtype).copy()
