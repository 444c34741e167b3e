"""Shared fixtures: seeded generators, the paper's setup, a dense-sampling oracle, a fake
clock, and a command signalled at a step of its progress line."""

from __future__ import annotations

import contextlib
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import eospp
from eospp.problem.assignment import assign_targets
from eospp.problem.step import StepProblem

DENSE_SAMPLES = 201  # samples of s per refinement level of the dense-sampling oracle
DENSE_LEVELS = 3


class FakeClock:
    """A clock that advances `tick` seconds every time it is read: the cost of any work is
    its readings, so deadlines are deterministic."""

    def __init__(self, tick: float) -> None:
        self.now, self.tick = 0.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


@pytest.fixture
def fake_clock() -> type[FakeClock]:
    """`FakeClock`, to build with a tick: `fake_clock(1e-6)`."""
    return FakeClock


def signal_at_step(command: list[str], steps: int, signum: int, stderr: Path, *,
                   env: dict[str, str], preexec_fn: Callable[[], None] | None = None,
                   then: Callable[[subprocess.Popen, Callable[[], None]], None] | None = None
                   ) -> int:
    """Run `command` (an `eospp run`) on a pseudo-terminal, so that it draws its progress
    line each step, its stderr into the file `stderr`, and send it `signum` once that line
    says `steps` steps are done; then `then(proc, read)` (more signals; `read()` takes what
    the terminal holds, so that no write of the run blocks), and read the terminal to its
    end; the exit status. Waiting for the line, not for a fixed time: at a load of 20 the
    imports and the warm-up alone outlast seconds of sleep, and a signal before the first
    step's record leaves nothing, or a run of 0 steps, to write."""
    import pty
    import select

    master, slave = pty.openpty()

    def read() -> None:
        if select.select([master], [], [], 0.01)[0]:
            with contextlib.suppress(OSError):
                os.read(master, 4096)

    with open(stderr, "w") as err:
        proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=slave, stderr=err,
                                env=env, preexec_fn=preexec_fn)
        os.close(slave)
        shown, mark = b"", f"step {steps}/".encode()
        end = time.monotonic() + 300
        try:
            while mark not in shown:
                assert time.monotonic() < end, "no progress line in 300 s"
                if select.select([master], [], [], 1.0)[0]:
                    try:
                        shown += os.read(master, 4096)
                    except OSError:  # the terminal closed: the command has ended
                        break
            assert proc.poll() is None, f"ended before step {steps}: {shown[-500:]!r}"
            proc.send_signal(signum)
            if then is not None:
                then(proc, read)
            while True:
                try:
                    if not os.read(master, 4096):
                        break
                except OSError:
                    break
            return proc.wait(timeout=120)
        finally:
            os.close(master)
            if proc.poll() is None:
                proc.kill()
                proc.wait()


@pytest.fixture
def signalled_at_step() -> Callable[..., int]:
    """`signal_at_step`: `signalled_at_step(command, steps, signal.SIGTERM, path, env=...)`."""
    return signal_at_step


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with a fixed seed for every test."""
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def paper_scenario() -> eospp.Scenario:
    """The paper's formation transition (built-in `calm`): 3x3 grid to a circle of 9."""
    return eospp.builtin_scenario("calm")


@pytest.fixture(scope="session")
def paper_start_and_targets(paper_scenario: eospp.Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Start positions (9, 2) and their Hungarian-assigned targets (9, 2), m."""
    start = paper_scenario.start_positions()
    points = paper_scenario.target_positions()
    return start, points[assign_targets(start, points)]


@pytest.fixture
def paper_problem(paper_scenario: eospp.Scenario,
                  paper_start_and_targets: tuple[np.ndarray, np.ndarray]) -> StepProblem:
    """The one-step problem at t = 0 of the paper's setup, with one static obstacle nearby."""
    start, targets = paper_start_and_targets
    lim = paper_scenario.limits
    return StepProblem.build(
        start, targets, speed_levels=np.asarray(lim.speed_levels), tau=lim.tau,
        d_uav=lim.d_uav, bounds=np.asarray(paper_scenario.bounds),
        obstacle_centers=[[36.0, 30.0]], obstacle_radii=[2.5], obstacle_clearance=lim.d_obs)


@pytest.fixture(scope="session")
def dense_min_distance() -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Oracle: min over sampled s in [0, 1] of |rel_start + s rel_displacement|.

    201 samples of [0, 1], then twice 201 samples around the best one so far (the distance
    is convex in s, so the minimiser lies within one spacing of the best sample). The result
    is an upper bound of the true minimum, within |rel_displacement| * 1e-6 m of it.
    rel_start, rel_displacement: (..., 2) float, broadcastable; returns the broadcast shape.
    """

    def oracle(rel_start: np.ndarray, rel_displacement: np.ndarray) -> np.ndarray:
        r0, d = np.broadcast_arrays(np.asarray(rel_start, float),
                                    np.asarray(rel_displacement, float))
        r0, d = r0[..., None, :], d[..., None, :]
        center = np.full((*r0.shape[:-2], 1), 0.5)
        half = 0.5
        best = np.full(r0.shape[:-2], np.inf)
        for _ in range(DENSE_LEVELS):
            s = np.clip(center + np.linspace(-half, half, DENSE_SAMPLES), 0.0, 1.0)
            dist = np.linalg.norm(r0 + s[..., None] * d, axis=-1)
            k = np.argmin(dist, axis=-1)
            best = np.minimum(best, np.take_along_axis(dist, k[..., None], -1)[..., 0])
            center = np.take_along_axis(s, k[..., None], -1)
            half = 2.0 * half / (DENSE_SAMPLES - 1)
        return best

    return oracle
