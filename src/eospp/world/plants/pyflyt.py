"""Simulated quadrotors (PyFlyt on pybullet) fly the planner's commands (optional).

`pip install "eospp[pyflyt]"`. One PyFlyt `Aviary` of `quadx` quadrotors (their own cascaded
PID flight controllers at 120 Hz, physics at 240 Hz) holds the swarm. Every planning step the
plant turns each command into a velocity set-point with the planner's own acceleration map
(`eospp.problem.dynamics.achieved_velocity`, from the velocity the quadrotor was measured to
fly: exactly the velocity the planner predicted), and flies it in PyFlyt's ground-velocity
mode (mode 6: vx, vy, yaw rate, vz) for τ seconds, τ · 120 control steps. A 2-D scenario
flies at the constant height `[plant] altitude`, held by a proportional climb rate; a 3-D
one flies the set-point's vertical velocity too, pulled onto the step's straight line in
z as in x and y (its start positions are the quadrotors' spawn points: a show's homes on
the ground). The
positions sampled at every control step are the path the world checks for separation and
clearance; the planner observes the measured positions and velocities at the end of the step.

The scenario's wind blows as a PyFlyt wind field (it acts through the airframe's drag, and
the velocity controllers work against it), not as the velocity added by eq. (2).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np

from eospp.geometry.lift import lifted
from eospp.observation import Limits
from eospp.problem.dynamics import achieved_velocity
from eospp.scenario import Instance
from eospp.world.plants.base import Motion, PlantUnavailable, planning_limits

PYFLYT_EXTRA = 'pip install "eospp[pyflyt]"'
CONTROL_HZ = 120  # PyFlyt QuadX's flight-controller rate (one Aviary.step)
MODE_GROUND_VELOCITY = 6  # PyFlyt QuadX flight mode: setpoint (vx, vy, yaw rate, vz)
CLIMB_GAIN = 1.0  # 1/s: vertical speed set-point per metre below the hover height
TRACK_GAIN = 10.0  # 1/s: velocity added per metre off the step's straight line (see step;
# chosen in docs/dynamics.md: at 1 m/s² the quadrotors then brake as the plant map predicts)
MAX_CLIMB = 1.0  # m/s


@contextlib.contextmanager
def _silenced() -> Iterator[None]:
    """pybullet prints its build banner, its argv and cursor-moving escape codes on the
    process's stdout (from C) when it loads and connects: point file descriptors 1 and 2
    (and Python's sys.stdout, sys.stderr) at /dev/null meanwhile, so standard output stays
    the run's summary or its one JSON object and stderr eospp's own messages."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink), \
                contextlib.redirect_stderr(sink):
            yield
    finally:
        with contextlib.suppress(Exception):  # what C buffered goes to /dev/null too
            ctypes.CDLL(None).fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def load_aviary() -> Any:
    """PyFlyt's Aviary class, or PlantUnavailable naming the extra."""
    try:
        with _silenced():
            from PyFlyt.core import Aviary
    except ImportError as exc:
        raise PlantUnavailable(f"plant.kind: 'pyflyt' needs the PyFlyt package ({exc.name} "
                               f"is missing): {PYFLYT_EXTRA}") from None
    return Aviary


class PyFlytPlant:
    """The swarm as PyFlyt quadrotors; see the module docstring."""

    name = "pyflyt"

    def __init__(self, instance: Instance, limits: Limits) -> None:
        """limits: what the planner plans with (the scenario's plus this plant's margins and
        acceleration limit, `eospp.world.plants.planning_limits`)."""
        aviary_class = load_aviary()
        sc = instance.scenario
        self.tau = sc.limits.tau
        self.dynamics = limits.dynamics
        self.altitude = sc.plant.altitude
        self.substeps = round(self.tau * CONTROL_HZ)
        if self.substeps < 1 or abs(self.substeps - self.tau * CONTROL_HZ) > 1e-9:
            raise PlantUnavailable(f"limits.tau: the pyflyt plant needs a multiple of "
                                   f"1/{CONTROL_HZ} s, got {self.tau:g}")
        self._instance = instance
        self._wind = np.zeros(3)
        n, self.dimension = instance.start.shape
        with _silenced():  # PyFlyt's world is 3D: a 2D run flies in it at the altitude
            self.aviary = aviary_class(start_pos=lifted(instance.start, self.altitude),
                                       start_orn=np.zeros((n, 3)), drone_type="quadx",
                                       render=False, seed=0)
        self.aviary.set_mode(MODE_GROUND_VELOCITY)
        if instance.wind_changes:
            self.aviary.register_wind_field_function(self._wind_field)
        self._setpoint = np.zeros((n, 4))

    def _wind_field(self, time: float, position: np.ndarray) -> np.ndarray:
        """PyFlyt's wind-field callback: the step's wind everywhere, (n, 3) float, m/s."""
        return np.broadcast_to(self._wind, (len(position), 3)).astype(float)

    def planning_limits(self, limits: Limits) -> Limits:
        return planning_limits(limits, self._instance.scenario.plant)

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 3) m and ground velocities (N, 3) m/s from the physics."""
        pos = np.empty((len(self.aviary.drones), 3))
        vel = np.empty_like(pos)
        for i, drone in enumerate(self.aviary.drones):
            p, _ = self.aviary.getBasePositionAndOrientation(drone.Id)
            v, _ = self.aviary.getBaseVelocity(drone.Id)
            pos[i], vel[i] = p, v
        return pos, vel

    def step(self, step: int, positions: np.ndarray, flown: np.ndarray,
             commanded: np.ndarray, wind: np.ndarray, active: np.ndarray) -> Motion:
        setpoints = np.where(active[:, None],
                             achieved_velocity(flown, commanded, self.dynamics, self.tau), 0.0)
        d = self.dimension
        self._wind[:d] = wind
        path = np.empty((self.substeps + 1, len(positions), d))
        path[0] = positions
        sp = self._setpoint
        sp[:, 2] = 0.0  # no yaw rate
        pos, vel = self.measured()
        start = pos[:, :d].copy()
        for k in range(self.substeps):
            # Feed-forward of the set-point plus a pull back onto the straight line the
            # planner predicted: PyFlyt's velocity loop alone lags a ramp by ~0.15 m/s, and
            # as every set-point starts from the measured velocity it then brakes at ~0.1
            # m/s² where the plant map says 1 (docs/dynamics.md).
            line = start + (k / CONTROL_HZ) * setpoints
            pull = setpoints + TRACK_GAIN * (line - pos[:, :d])
            sp[:, 0:2] = pull[:, :2]
            sp[:, 3] = pull[:, 2] if d == 3 else np.clip(  # 2D: hold the altitude
                CLIMB_GAIN * (self.altitude - pos[:, 2]), -MAX_CLIMB, MAX_CLIMB)
            self.aviary.set_all_setpoints(sp)
            self.aviary.step()
            pos, vel = self.measured()
            path[k + 1] = pos[:, :d]
        end = pos[:, :d].copy()
        return Motion(positions=end, velocities=(end - positions) / self.tau,
                      flown=vel[:, :d].copy(), setpoints=setpoints, path=path)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.aviary.disconnect()


__all__ = ["CONTROL_HZ", "PYFLYT_EXTRA", "PyFlytPlant", "load_aviary"]
