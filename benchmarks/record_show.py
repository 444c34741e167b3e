"""A record-size drone-show transition as a benchmark input: a 3D block at show spacing
(3 m) to a sphere at the same spacing, for any N (16,000 by default), written as a scenario
file rather than shipped in the package.

    PYTHONPATH=src python benchmarks/record_show.py --n 16000 --out show-16000.toml
    PYTHONPATH=src python -m eospp run show-16000.toml --offline --json

The block is as cubic as N allows (layers x rows x cols = N), 3 m apart, centred on the
sphere's centre; the sphere's points are a Fibonacci sphere (`eospp.scenario.formations`)
of radius SPACING * sqrt(N / 4 pi) / SPHERE_PACKING, so neighbours are at least SPACING
apart; d_uav 1.5 m, top speed 2 m/s, max_vertical_speed 2 m/s.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

SPACING = 3.0  # m, show spacing
SPHERE_PACKING = 0.85  # a Fibonacci sphere's nearest pair is ~0.87 of its mean spacing
SPEED_LEVELS = [0.0, 0.75, 1.5, 2.0]  # m/s
MAX_VERTICAL_SPEED = 2.0  # m/s


def _factor3(n: int) -> tuple[int, int, int]:
    """(layers, rows, cols) with product n, as near a cube as n allows."""
    best = (1, 1, n)
    for a in range(1, round(n ** (1 / 3)) + 2):
        if n % a:
            continue
        for b in range(a, math.isqrt(n // a) + 1):
            if (n // a) % b == 0:
                c = n // a // b
                if max(a, b, c) < max(best):
                    best = (a, b, c)
    return best


def show_data(n: int, max_steps: int = 1000) -> dict:
    """The scenario data (as a TOML file holds it) of the n-drone transition."""
    layers, rows, cols = _factor3(n)
    radius = round(SPACING * math.sqrt(n / (4.0 * math.pi)) / SPHERE_PACKING, 1)
    side = float(math.ceil(radius) * 2 + 60)
    centre = [side / 2.0, side / 2.0, side / 2.0 - 10.0]
    return {
        "name": f"show-{n}-3d",
        "description": f"{n} drones, a {cols}x{rows}x{layers} block at {SPACING:g} m to a "
                       f"sphere of radius {radius:.1f} m at {SPACING:g} m spacing",
        "workspace": {"bounds": [[0.0, side], [0.0, side], [0.0, side - 20.0]]},
        "swarm": {"start": {"kind": "grid", "rows": rows, "cols": cols, "layers": layers,
                            "spacing": SPACING, "center": centre},
                  "target": {"kind": "sphere", "count": n, "radius": radius,
                             "center": centre}},
        "limits": {"tau": 0.2, "speed_levels": SPEED_LEVELS, "d_uav": 1.5, "d_obs": 1.0,
                   "max_vertical_speed": MAX_VERTICAL_SPEED},
        "run": {"max_steps": max_steps, "offline": True},
    }


def show_scenario(n: int, max_steps: int = 1000):
    """The n-drone transition as a checked `Scenario`."""
    from eospp.scenario.reader import scenario_from_dict

    return scenario_from_dict(show_data(n, max_steps))


def main() -> None:
    from eospp.scenario.families import to_toml

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=16_000)
    parser.add_argument("--max-steps", type=int, default=1000)
    parser.add_argument("--out", default="show-16000.toml")
    a = parser.parse_args()
    show_scenario(a.n, a.max_steps)  # refused here, in one line, if the file would be
    Path(a.out).write_text(to_toml(show_data(a.n, a.max_steps)))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
