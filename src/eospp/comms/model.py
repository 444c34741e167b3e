"""The `[comms]` table: how the UAVs' broadcasts travel, and its named presets.

A message leaves its sender `rate` times a second (None: once a planning step), reaches
every UAV within `range` m of the sender at the moment it is sent, each copy lost with
probability `loss`, else delivered after `delay` + U(0, `jitter`) s; without `reorder` the
copies of one sender to one receiver arrive in the order they were sent (a late one holds
back the ones behind it), with it each copy arrives on its own delay. A neighbour not
heard for `forget` s is taken to be out of range and is no longer kept clear of. Absent, it
follows from the network (`Comms.silence`): never without a range (a UAV that cannot hear
another keeps clear of all the places it could have reached); with one, long enough that a
neighbour within range goes unheard that long with probability at most `UNHEARD`. (Never
with a range froze a swarm that spread wider than it.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import StrEnum

MAX_RATE = 1000.0  # Hz: above this a planning step of 0.2 s sends 200 messages a UAV
UNHEARD = 1e-6  # the derived `forget`: a link within range loses every broadcast of that
# long with at most this probability (lossy's explicit 2 s: 0.3^10, 6e-6)


@dataclass(frozen=True)
class Comms:
    """The network the UAVs broadcast on (the `[comms]` table)."""

    rate: float | None = None  # Hz, broadcasts a second per UAV (None: one each step)
    range: float = math.inf  # m, no copy reaches a UAV farther from the sender
    delay: float = 0.0  # s, the fixed part of a copy's delay
    jitter: float = 0.0  # s, the random part: U(0, jitter) added to `delay`
    loss: float = 0.0  # probability that a copy within range is lost
    reorder: bool = False  # copies of one link may overtake each other
    forget: float | None = None  # s, a neighbour silent this long is taken to be out of
    # range (None: derived from the rest, `silence`)

    def __post_init__(self) -> None:
        for name in ("delay", "jitter"):
            _nonneg(name, getattr(self, name))
        _positive("range", self.range)
        object.__setattr__(self, "range", float(self.range))
        if self.forget is not None:
            _positive("forget", self.forget)
            if math.isinf(self.forget):
                raise ValueError("comms.forget: must be finite (absent: derived from the "
                                 "network, never without a range), got inf")
            object.__setattr__(self, "forget", float(self.forget))
        loss = self.loss
        if (isinstance(loss, bool) or not isinstance(loss, int | float)
                or not 0.0 <= loss < 1.0):
            raise ValueError(f"comms.loss: must be a probability in [0, 1), got {loss!r}")
        object.__setattr__(self, "loss", float(loss))
        if self.rate is not None:
            rate = self.rate
            if (isinstance(rate, bool) or not isinstance(rate, int | float)
                    or not 0.0 < rate <= MAX_RATE):
                raise ValueError(f"comms.rate: must be a number in (0, {MAX_RATE:g}] Hz, got "
                                 f"{rate!r}")
            object.__setattr__(self, "rate", float(rate))
        if not isinstance(self.reorder, bool):
            raise ValueError(f"comms.reorder: must be true or false, got {self.reorder!r}")

    def silence(self, tau: float) -> float:
        """s: how long a neighbour may go unheard before it is taken to be out of range
        (planning steps of `tau` s). `forget` when given; else never (inf) without a range,
        and with one the broadcasts a link may lose in a row (the fewest m with loss^m <=
        `UNHEARD`), one broadcast interval more for the word that does arrive and one for
        the clock's steps, plus the longest delay."""
        if self.forget is not None:
            return self.forget
        if math.isinf(self.range):
            return math.inf
        lost, chance = 0, 1.0  # by products, not logarithms: the same on every CPU
        while self.loss > 0.0 and chance > UNHEARD:  # ends: loss < 1
            chance *= self.loss
            lost += 1
        interval = tau if self.rate is None else 1.0 / self.rate
        return (lost + 2) * interval + self.delay + self.jitter

    def table(self) -> dict[str, object]:
        """The `[comms]` table of a file that reads back as this (inf range left out)."""
        out: dict[str, object] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None or (f.name == "range" and math.isinf(value)):
                continue
            out[f.name] = value
        return out


def _positive(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ValueError(f"comms.{name}: must be a number > 0 (inf: none), got {value!r}")


def _nonneg(name: str, value: object) -> None:
    if (isinstance(value, bool) or not isinstance(value, int | float)
            or not math.isfinite(value) or value < 0):
        raise ValueError(f"comms.{name}: must be a finite number >= 0 s, got {value!r}")


class CommsPreset(StrEnum):
    """The named networks of `--comms`."""

    IDEAL = "ideal"  # every message, everywhere, at once
    WIFI = "wifi"  # 50 m, 20-50 ms, 5 % lost (silent 1.45 s: out of range)
    LOSSY = "lossy"  # 15 m, 0.1-0.3 s, 30 % lost, re-ordered, silent 2 s: out of range


PRESETS: dict[CommsPreset, Comms] = {
    CommsPreset.IDEAL: Comms(),
    CommsPreset.WIFI: Comms(range=50.0, delay=0.02, jitter=0.03, loss=0.05),
    CommsPreset.LOSSY: Comms(range=15.0, delay=0.1, jitter=0.2, loss=0.3, reorder=True,
                             forget=2.0),
}


def comms_preset(name: str) -> Comms:
    """The `Comms` of a preset name; ValueError naming the choices."""
    try:
        return PRESETS[CommsPreset(name)]
    except ValueError:
        raise ValueError(f"comms: unknown preset {name!r} (choose from "
                         f"{', '.join(CommsPreset)})") from None
