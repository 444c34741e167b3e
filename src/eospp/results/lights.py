"""The drones' lights: a colour per formation point, faded linearly over each transition.

A waypoint's `colors` (`eospp.scenario.model.Waypoint`) give each of its target points a
colour; a drone shows the colour of the point it flies to. When its target's colour changes
(a new leg begins), the drone fades linearly from the old colour, at the last sample of the
old leg, to the new one, reached at the first sample it is within the run's arrival
tolerance of its new target (or when the next change begins, if sooner). A target with no
colour keeps the drone's colour; a drone starts in its first target's colour (white if
that has none).

Colours are 8-bit RGB, linear between keyframes. The keyframes fall on sample times, so the
colour at every sample (`sample_colors`) is what a show tool plays there, and the same
numbers go to every export. In a Skybrush show (`light_program`) a drone's keyframes are
the bytecode that Skybrush's light player runs: SET_COLOR (0x04) at t = 0, then per keyframe
FADE_TO_COLOR (0x08) or SLEEP (0x02), then END (0x00); each duration a varint (7 bits a
byte, least significant first) of 20 ms units.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from eospp.scenario.model import Scenario
from eospp.world.record import RunResult

WHITE = (255, 255, 255)
LIGHT_UNIT = 0.02  # s, the duration unit of the light bytecode
CMD_END, CMD_SLEEP, CMD_SET_COLOR, CMD_FADE_TO_COLOR = 0x00, 0x02, 0x04, 0x08


class LightKeys(NamedTuple):
    """One drone's light: keyframes at sample indices, linear between them."""

    samples: np.ndarray  # (K,) int, sample indices, increasing, first 0 and last T
    rgb: np.ndarray  # (K, 3) uint8


def hex_rgb(color: str) -> tuple[int, int, int]:
    """(r, g, b) of a "#rrggbb" colour."""
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16)


def target_colors(scenario: Scenario) -> np.ndarray:
    """(K·N, 3) float: the colour of every target point, in the order of the run's
    `target_points` (leg by leg); NaN rows for a point with no colour."""
    n = len(scenario.start_positions())
    legs = scenario.leg_positions()
    out = np.full((sum(len(g) for g in legs), 3), np.nan)
    row = 0
    for points, colors in zip(legs, scenario.leg_colors(), strict=True):
        if colors:
            rgb = np.array([hex_rgb(c) for c in colors], dtype=float)
            out[row:row + len(points)] = rgb if len(rgb) == len(points) else rgb[0]
        row += len(points) if len(points) else n
    return out


def white_keys(samples: int, n: int) -> list[LightKeys]:
    """`n` drones lit white over `samples` samples."""
    white = np.array([WHITE, WHITE], dtype=np.uint8)
    return [LightKeys(np.array([0, max(samples - 1, 0)]), white) for _ in range(n)]


def light_keys(result: RunResult, colors: np.ndarray | None) -> list[LightKeys]:
    """Each drone's light over the run (see the module doc); white throughout without
    `colors` ((K·N, 3) float, `target_colors`)."""
    samples, n = result.positions.shape[:2]
    last = samples - 1
    if colors is None or not np.isfinite(colors).any():
        return white_keys(samples, n)
    white = np.array(WHITE, dtype=float)
    colors = np.asarray(colors, dtype=float)
    assigned = np.asarray(result.assignment)  # (T+1, N)
    targets = np.asarray(result.target_points, dtype=float)
    safe = np.clip(assigned, 0, len(targets) - 1)
    gap = np.linalg.norm(np.asarray(result.positions, float) - targets[safe], axis=2)
    arrived = (gap <= result.arrival_tolerance + 1e-9) & (assigned >= 0)  # (T+1, N)
    goal = np.full((samples, n, 3), np.nan)  # the colour of each drone's target
    ok = assigned >= 0
    goal[ok] = colors[assigned[ok]]
    goal[0] = np.where(np.isnan(goal[0]), white, goal[0])
    has = ~np.isnan(goal[..., 0])  # no colour (or dropped out): keep the one it had
    last_with = np.maximum.accumulate(np.where(has, np.arange(samples)[:, None], 0), axis=0)
    goal = goal[last_with, np.arange(n)[None, :]]  # (T+1, N, 3)
    moved = np.any(goal[1:] != goal[:-1], axis=2)  # (T, N): a new colour at sample k + 1
    keys = []
    for uav in range(n):
        change = [int(k) for k in np.flatnonzero(moved[:, uav]) + 1]
        frames, rgb = [0], [goal[0, uav]]
        for i, k in enumerate(change):
            if k - 1 > frames[-1]:
                frames.append(k - 1)
                rgb.append(goal[k - 1, uav])
            stop = change[i + 1] - 1 if i + 1 < len(change) else last
            reach = np.flatnonzero(arrived[k:stop + 1, uav])
            end = max(k, k + int(reach[0]) if reach.size else int(stop))
            frames.append(end)  # > frames[-1]: the last fade ended by k - 1
            rgb.append(goal[k, uav])
        if frames[-1] < last:
            frames.append(last)
            rgb.append(goal[last, uav])
        keys.append(LightKeys(np.array(frames, dtype=int),
                              np.rint(np.array(rgb)).astype(np.uint8)))
    return keys


def sample_colors(keys: list[LightKeys], samples: int) -> np.ndarray:
    """(samples, N, 3) uint8: each drone's colour at every sample, linear between keys."""
    steps = np.arange(samples)
    out = np.empty((samples, len(keys), 3), dtype=np.uint8)
    for uav, key in enumerate(keys):
        for c in range(3):
            out[:, uav, c] = np.rint(np.interp(steps, key.samples, key.rgb[:, c].astype(float)))
    return out


# --- Skybrush light bytecode ----------------------------------------------------------------

def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def light_program(key: LightKeys, tau: float, start_time: float = 0.0) -> bytes:
    """One drone's light as Skybrush light bytecode (see the module doc). Key times are
    start_time + sample·τ (s; the show time of the first sample, as the trajectory's),
    rounded to the 20 ms unit from t = 0 (so rounding does not add up over the show); the
    first colour is set at t = 0 and held until the first key."""
    units = np.rint((start_time + key.samples * tau) / LIGHT_UNIT).astype(np.int64)
    r, g, b = (int(v) for v in key.rgb[0])
    code = bytearray([CMD_SET_COLOR, r, g, b]) + _varint(0)
    if units[0] > 0:
        code += bytes([CMD_SLEEP]) + _varint(int(units[0]))
    for k in range(1, len(units)):
        duration = int(units[k] - units[k - 1])
        if np.array_equal(key.rgb[k], key.rgb[k - 1]):
            code += bytes([CMD_SLEEP]) + _varint(duration)
        else:
            code += bytes([CMD_FADE_TO_COLOR, *(int(v) for v in key.rgb[k])]) + _varint(duration)
    code.append(CMD_END)
    return bytes(code)


def read_light_program(code: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Keyframes of a light bytecode of SET_COLOR, FADE_TO_COLOR, SLEEP and END: times
    (K,) float, s, and colours (K, 3) float, linear between them. Another command is a
    ValueError naming it."""
    t, rgb, pos, now = [], [], 0, 0
    current: tuple[float, ...] = (0.0, 0.0, 0.0)

    def varint() -> int:
        nonlocal pos
        value, shift = 0, 0
        while True:
            if pos >= len(code):
                raise ValueError("light program: ends inside a duration")
            byte = code[pos]
            pos += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if not byte & 0x80:
                return value

    while pos < len(code):
        cmd = code[pos]
        pos += 1
        if cmd == CMD_END:
            break
        if cmd in (CMD_SET_COLOR, CMD_FADE_TO_COLOR):
            color = tuple(float(v) for v in code[pos:pos + 3])
            pos += 3
            duration = varint()
            if cmd == CMD_SET_COLOR:
                t.append(now * LIGHT_UNIT)
                rgb.append(color)
                now += duration
                t.append(now * LIGHT_UNIT)
                rgb.append(color)
            else:
                t.append(now * LIGHT_UNIT)
                rgb.append(current)
                now += duration
                t.append(now * LIGHT_UNIT)
                rgb.append(color)
            current = color
        elif cmd == CMD_SLEEP:
            t.append(now * LIGHT_UNIT)
            rgb.append(current)
            now += varint()
            t.append(now * LIGHT_UNIT)
            rgb.append(current)
        else:
            raise ValueError(f"light program: command 0x{cmd:02x} at byte {pos - 1} is not "
                             "one this reader knows")
    return np.array(t, dtype=float), np.array(rgb, dtype=float).reshape(-1, 3)


def play_light_program(code: bytes, t: np.ndarray) -> np.ndarray:
    """(K, 3) float: the colour a light bytecode shows at times `t` (K,) s; after its end the
    last colour stays."""
    times, rgb = read_light_program(code)
    if not len(times):
        return np.zeros((len(t), 3))
    # a SET_COLOR jump is two keys at one time: np.interp takes the later one from then on
    return np.column_stack([np.interp(t, times, rgb[:, c]) for c in range(3)])

