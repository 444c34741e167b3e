"""A decentralised flight as operating-system processes: this process is the world (it
simulates the physics and is the only one that knows the truth), each UAV an agent process
(`eospp agent`, `eospp.comms.zenoh_transport.run_agent`) that plans on its own state and on
the messages its neighbours really sent it over Zenoh, on the loopback interface.

The flight starts once every agent is up and hears every other (each agent's `ready` names
the agents whose `ready` it has heard). Steps are in lock-step: the world sends every agent
its observed state, waits for every
control (a UAV whose control has not come within `CONTROL_TIMEOUT` s hovers, counted as a
late control), executes them and goes on. The agents broadcast to each other directly;
the one-way latency of their messages is measured by each receiver from the sender's wall
clock (one machine: one clock) and reported in the record's `comms` object.
"""

from __future__ import annotations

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
from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.problem.assignment import assign_targets
from eospp.scenario import Scenario
from eospp.world.loop import StepOutcome, fly
from eospp.world.record import RunResult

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
    SeedSequence(seed), each agent its planner's. The step loop is the world's own
    (`eospp.world.loop.fly`); the agents stand in for its planner (`AgentSwarm`)."""
    zenoh = zenoh_module()
    scenario.validate()
    world_ss, _, fault_ss = np.random.SeedSequence(seed).spawn(3)
    instance = scenario.instantiate(np.random.default_rng(world_ss))
    swarm = AgentSwarm(zenoh, scenario, scenario_arguments, instance, seed, budget)
    try:
        return fly(instance, swarm, rng=np.random.default_rng(fault_ss), seed=seed,
                   on_step=on_step)
    finally:
        swarm.close()


class AgentSwarm:
    """The agent processes as the world loop's planner: `prepare` waits until every agent
    is up, `plan` sends each flying UAV its observed state and collects the controls
    (lock-step: a UAV whose control has not come within `CONTROL_TIMEOUT` s hovers, counted
    as a late control), `comms_statistics` stops the agents and reads their latency
    reports, `close` stops them (if still running) and closes the session."""

    name = "eospp-dec"  # the planner the agents fly, as the record names it

    def __init__(self, zenoh: Any, scenario: Scenario, scenario_arguments: Sequence[str],
                 instance: Any, seed: int, budget: Budget | None) -> None:
        self.assign = getattr(DecentralisedPlanner(scenario.planner,
                                                   budget or Budget(generations=1),
                                                   np.random.default_rng(0)),
                              "assign", assign_targets)
        self.instance = instance
        self.n = n = len(instance.start)
        run = uuid.uuid4().hex[:12]
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.session = zenoh.open(zenoh_config([self.endpoint], []))
        self.controls: queue.Queue[tuple[int, np.ndarray]] = queue.Queue()
        self.ready: dict[int, set[int]] = {}  # agent → the agents it hears
        self.reports: dict[int, np.ndarray] = {}
        self.lock = threading.Lock()
        self.late = 0
        self.plan_times = Histogram()
        self.closed = False

        def uav_of(sample: Any) -> int:
            return int(str(sample.key_expr).rsplit("/", 1)[1])

        def on_ready(sample: Any) -> None:
            heard = np.frombuffer(sample.payload.to_bytes(), dtype=np.int64)
            with self.lock:
                self.ready[uav_of(sample)] = {int(k) for k in heard}

        def on_report(sample: Any) -> None:
            with self.lock:
                self.reports[uav_of(sample)] = np.frombuffer(sample.payload.to_bytes(),
                                                             dtype=float)

        self.subscribers = [
            self.session.declare_subscriber(key(run, "ready", "*"), on_ready),
            self.session.declare_subscriber(key(run, "report", "*"), on_report),
            self.session.declare_subscriber(key(run, "control", "*"), lambda s: self.controls.put(
                (uav_of(s), np.frombuffer(s.payload.to_bytes(), dtype=float)))),
        ]
        self.states = [self.session.declare_publisher(key(run, "state", k)) for k in range(n)]
        self.stop = self.session.declare_publisher(key(run, "stop"))
        command = [sys.executable, "-m", "eospp", "agent", *scenario_arguments, "--connect",
                   self.endpoint, "--run", run, "--seed", str(seed), *budget_arguments(budget)]
        self.agents = [subprocess.Popen([*command, "--id", str(k)], env=os.environ.copy(),
                                        stdout=subprocess.DEVNULL)
                       for k in range(n)]

    def prepare(self, observation: Observation) -> None:
        """Wait until every agent is up and hears every other (RuntimeError after
        `START_TIMEOUT` s, or when one has exited)."""
        start = time.monotonic()
        everyone = set(range(self.n))
        while True:
            with self.lock:
                linked = sum(heard >= everyone - {k} for k, heard in self.ready.items())
                up = len(self.ready)
            if linked == self.n:
                return
            if time.monotonic() - start > START_TIMEOUT or any(
                    a.poll() is not None for a in self.agents):
                raise RuntimeError(f"eospp fly --processes: {self.n - up} of {self.n} agents "
                                   f"did not come up and {self.n - linked} did not hear every "
                                   f"other within {START_TIMEOUT:g} s")
            time.sleep(0.05)

    def plan(self, obs: Observation) -> Plan:
        """The flying UAVs' controls of this step, as their agents sent them."""
        ids = obs.ids()
        assert obs.velocities is not None  # zeros when not given
        for i, k in enumerate(ids):
            self.states[k].put(encode_state(
                step=obs.step, position=obs.positions[i], velocity=obs.velocities[i],
                target=obs.targets[i], obstacle_centers=obs.obstacle_centers,
                obstacle_radii=obs.obstacle_radii,
                obstacle_velocities=obs.obstacle_velocities,
                obstacle_clearance=obs.obstacle_clearance, flying=ids,
                start=self.instance.start, targets=obs.targets))
        got: dict[int, np.ndarray] = {}
        deadline = time.monotonic() + CONTROL_TIMEOUT
        while len(got) < len(ids) and time.monotonic() < deadline:
            try:
                uav, values = self.controls.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                break
            if int(values[0]) == obs.step:
                got[uav] = values
        self.late += len(ids) - len(got)
        row = np.array([got.get(int(k), np.array([obs.step, 0, 0.0, 0.0, 0.0, 0.0]))
                        for k in ids])
        self.plan_times.add(row[:, 5])
        return Plan(levels=row[:, 1].astype(np.int64), headings=row[:, 2],
                    speeds=row[:, 3], feasible=bool(row[:, 4].all()))

    def comms_statistics(self) -> dict[str, Any]:
        """The record's `comms` object: latencies the agents measured, late controls and
        the agents' own planning times. Stops the agents first, to read their reports."""
        self.close()
        latency = Histogram()
        with self.lock:
            for values in self.reports.values():
                latency.add(values)

        def ms(h: Histogram, q: float) -> float | None:
            value = h.percentile(q)
            return None if value is None else value * 1000.0

        return {"transport": "zenoh", "processes": self.n, "endpoint": self.endpoint,
                "delivered": latency.total, "late_controls": self.late,
                "agents_reporting": len(self.reports),
                "latency_ms_p50": ms(latency, 50), "latency_ms_p99": ms(latency, 99),
                "agent_plan_ms_p50": ms(self.plan_times, 50),
                "agent_plan_ms_p99": ms(self.plan_times, 99)}

    def close(self) -> None:
        """Tell the agents to stop, wait (up to `REPORT_TIMEOUT` s) for their reports and
        their exit (killed after that), and close the session; once."""
        if self.closed:
            return
        self.closed = True
        self.stop.put(b"")
        end = time.monotonic() + REPORT_TIMEOUT
        while time.monotonic() < end:
            with self.lock:
                if len(self.reports) == self.n:
                    break
            time.sleep(0.05)
        for a in self.agents:
            try:
                a.wait(timeout=REPORT_TIMEOUT)
            except subprocess.TimeoutExpired:
                a.kill()
                a.wait()
        for s in self.subscribers:
            s.undeclare()
        self.session.close()
