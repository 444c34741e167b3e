"""A decentralised flight as operating-system processes: this process is the world (it
simulates the physics and is the only one that knows the truth), each UAV an agent process
(`eospp agent`, `eospp.comms.zenoh_transport.run_agent`) that plans on its own state and on
the messages its neighbours really sent it over Zenoh, on the loopback interface.

Steps are in lock-step: the world sends every agent its observed state, waits for every
control (a UAV whose control has not come within `CONTROL_TIMEOUT` s hovers, counted as a
late control), executes them and goes on. The agents broadcast to each other directly;
the one-way latency of their messages is measured by each receiver from the sender's wall
clock (one machine: one clock) and reported in the record's `comms` object.
"""

from __future__ import annotations

import json
import os
import queue
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from eospp.comms.decentralised import DecentralisedPlanner
from eospp.comms.network import Histogram
from eospp.comms.zenoh_transport import (
    START_TIMEOUT,
    encode_state,
    key,
    zenoh_config,
    zenoh_module,
)
from eospp.observation import Plan
from eospp.optimizers.budget import Budget
from eospp.problem.assignment import assign_targets
from eospp.scenario import Scenario
from eospp.world.loop import StepOutcome, World, run_result
from eospp.world.record import Outcome, RunResult, StepRecord

CONTROL_TIMEOUT = 30.0  # s, for an agent's control of a step
REPORT_TIMEOUT = 5.0  # s, for the agents' latency reports after the stop


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def budget_arguments(budget: Budget | None) -> list[str]:
    """The `eospp agent` options of a budget (none: the scenario's default)."""
    if budget is None:
        return []
    if budget.generations is not None:
        return ["--generations", str(budget.generations)]
    if budget.seconds is not None:
        return ["--budget-ms", repr(budget.seconds * 1000.0)]
    raise ValueError("budget: an agent takes generations or seconds")


def fly_processes(scenario: Scenario, scenario_arguments: Sequence[str], seed: int = 0,
                  budget: Budget | None = None,
                  on_step: Callable[[StepOutcome], None] | None = None) -> RunResult:
    """Fly `scenario` with one `eospp agent` process per UAV (started with
    `scenario_arguments`, the FILE or --scenario NAME they load) over Zenoh; the world
    here. The same seeds as `eospp.world.loop.run`: world, planner and faults streams of
    SeedSequence(seed), each agent its planner's."""
    zenoh = zenoh_module()
    scenario.validate()
    world_ss, _, fault_ss = np.random.SeedSequence(seed).spawn(3)
    instance = scenario.instantiate(np.random.default_rng(world_ss))
    assign = getattr(DecentralisedPlanner(scenario.planner, budget or Budget(generations=1),
                                          np.random.default_rng(0)), "assign", assign_targets)
    world = World(instance, np.random.default_rng(fault_ss), assign=assign,
                  planner_assigns=True)
    n = len(instance.start)
    run = uuid.uuid4().hex[:12]
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    session = zenoh.open(zenoh_config([endpoint], []))
    controls: queue.Queue[tuple[int, np.ndarray]] = queue.Queue()
    ready: set[int] = set()
    reports: dict[int, np.ndarray] = {}
    lock = threading.Lock()

    def uav_of(sample: Any) -> int:
        return int(str(sample.key_expr).rsplit("/", 1)[1])

    def on_ready(sample: Any) -> None:
        with lock:
            ready.add(uav_of(sample))

    def on_report(sample: Any) -> None:
        with lock:
            reports[uav_of(sample)] = np.frombuffer(sample.payload.to_bytes(), dtype=float)

    subscribers = [
        session.declare_subscriber(key(run, "ready", "*"), on_ready),
        session.declare_subscriber(key(run, "report", "*"), on_report),
        session.declare_subscriber(key(run, "control", "*"), lambda s: controls.put(
            (uav_of(s), np.frombuffer(s.payload.to_bytes(), dtype=float)))),
    ]
    states = [session.declare_publisher(key(run, "state", k)) for k in range(n)]
    stop = session.declare_publisher(key(run, "stop"))
    command = [sys.executable, "-m", "eospp", "agent", *scenario_arguments, "--connect",
               endpoint, "--run", run, "--seed", str(seed), *budget_arguments(budget)]
    agents = [subprocess.Popen([*command, "--id", str(k)], env=os.environ.copy(),
                               stdout=subprocess.DEVNULL)
              for k in range(n)]
    records: list[StepRecord] = []
    late = 0
    plan_times = Histogram()
    outcome: Outcome | None = None
    try:
        start = time.monotonic()
        while True:
            with lock:
                if len(ready) == n:
                    break
            if time.monotonic() - start > START_TIMEOUT or any(
                    a.poll() is not None for a in agents):
                raise RuntimeError(f"eospp fly --processes: {n - len(ready)} of {n} agents "
                                   f"did not come up within {START_TIMEOUT:g} s")
            time.sleep(0.05)
        while not world.done:
            obs = world.observe()
            ids = obs.ids()
            t0 = time.perf_counter()
            assert obs.velocities is not None  # zeros when not given
            for i, k in enumerate(ids):
                states[k].put(encode_state(
                    step=obs.step, position=obs.positions[i], velocity=obs.velocities[i],
                    target=obs.targets[i], obstacle_centers=obs.obstacle_centers,
                    obstacle_radii=obs.obstacle_radii,
                    obstacle_velocities=obs.obstacle_velocities,
                    obstacle_clearance=obs.obstacle_clearance, flying=ids,
                    start=instance.start))
            got: dict[int, np.ndarray] = {}
            deadline = time.monotonic() + CONTROL_TIMEOUT
            while len(got) < len(ids) and time.monotonic() < deadline:
                try:
                    uav, values = controls.get(timeout=max(deadline - time.monotonic(), 0.0))
                except queue.Empty:
                    break
                if int(values[0]) == obs.step:
                    got[uav] = values
            elapsed = time.perf_counter() - t0
            late += len(ids) - len(got)
            row = np.array([got.get(int(k), np.array([obs.step, 0, 0.0, 0.0, 0.0, 0.0]))
                            for k in ids])
            plan_times.add(row[:, 5])
            plan = Plan(levels=row[:, 1].astype(np.int64), headings=row[:, 2],
                        speeds=row[:, 3], feasible=bool(row[:, 4].all()))
            done = world.step(plan, plan_time=elapsed)
            records.append(done.record)
            if on_step is not None:
                on_step(done)
        outcome = world.outcome
    except KeyboardInterrupt:
        outcome = Outcome.INTERRUPTED
    finally:
        stop.put(b"")
        end = time.monotonic() + REPORT_TIMEOUT
        while time.monotonic() < end:
            with lock:
                if len(reports) == n:
                    break
            time.sleep(0.05)
        for a in agents:
            try:
                a.wait(timeout=REPORT_TIMEOUT)
            except subprocess.TimeoutExpired:
                a.kill()
                a.wait()
        for s in subscribers:
            s.undeclare()
        session.close()
        world.close()
    latency = Histogram()
    with lock:
        for values in reports.values():
            latency.add(values)

    def ms(h: Histogram, q: float) -> float | None:
        value = h.percentile(q)
        return None if value is None else value * 1000.0

    comms = {"transport": "zenoh", "processes": n, "endpoint": endpoint,
             "delivered": latency.total, "late_controls": late,
             "agents_reporting": len(reports),
             "latency_ms_p50": ms(latency, 50), "latency_ms_p99": ms(latency, 99),
             "agent_plan_ms_p50": ms(plan_times, 50), "agent_plan_ms_p99": ms(plan_times, 99)}
    return run_result(world, records, planner="eospp-dec", seed=seed,
                      outcome=outcome, comms=json.dumps(comms) if records else None)
