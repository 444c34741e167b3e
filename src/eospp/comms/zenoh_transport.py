"""The UAV agents as operating-system processes, talking over Zenoh (peer to peer, no
broker): the agent's side, and what the world process shares with it.

Key expressions, under `eospp/<run>/`: `state/<k>` (world → agent k: its observed state
for a step, `encode_state`), `control/<k>` (agent k → world: its control for the step),
`uav/<k>` (agent k → every agent: its broadcast, `eospp.comms.message`), `ready/<k>` (agent
k → world and every agent: up, and the ids of the agents whose `ready` it has heard, so the
world starts the flight only once every agent hears every other), `report/<k>` (agent k →
world: its measured latencies when the flight ends), and `stop` (world → all). An agent
plans exactly as in the emulator (`DecentralisedPlanner.plan_one`) on the messages that
really arrived.
"""

from __future__ import annotations

import io
import json
import queue
import threading
import time
from typing import Any

import numpy as np

from eospp.comms.decentralised import DecentralisedPlanner
from eospp.comms.message import decode, encode
from eospp.comms.model import Comms
from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.base import require_extra
from eospp.planners.settings import PlannerSettings

COMMS_EXTRA = 'pip install "eospp[comms]"'
START_TIMEOUT = 300.0  # s, for every agent to come up, and for an agent to hear a state (at a
# load of 18 on two cores nine agents took 44 s to import and come up, and at 26 more than 60)
WORD_TIMEOUT = 5.0  # s an agent waits for the flying UAVs' words of the last step before it
# plans without the missing ones (as lost): the world's lock-step waits far longer for controls


def zenoh_module() -> Any:
    """The zenoh package, or PlannerUnavailable naming the extra."""
    return require_extra("zenoh", "eospp-dec --processes", COMMS_EXTRA)


def zenoh_config(listen: list[str], connect: list[str]) -> Any:
    """A peer-mode configuration on explicit endpoints, no multicast scouting (so no
    broker and no traffic beyond the given interfaces)."""
    zenoh = zenoh_module()
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    return config


def key(run: str, *parts: object) -> str:
    return "/".join(["eospp", run, *(str(p) for p in parts)])


def encode_state(**arrays: Any) -> bytes:
    """An agent's state for one step as bytes (a .npz of its arrays)."""
    buffer = io.BytesIO()
    # numpy's stubs: mypy matches the ** mapping against allow_pickle: bool as well
    np.savez(buffer, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
    return buffer.getvalue()


def decode_state(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def run_agent(uav: int, settings: PlannerSettings, budget: Budget, limits: Limits,
              bounds: np.ndarray, rng: np.random.Generator, connect: str, run: str) -> int:
    """Fly UAV `uav` until the world says stop: every state it receives is planned on with
    what it has heard, answered with its control, and broadcast. Returns 0, or 1 when no
    state came for `START_TIMEOUT` s."""
    zenoh = zenoh_module()
    session = zenoh.open(zenoh_config(["tcp/127.0.0.1:0"], [connect]))
    states: queue.Queue[bytes | None] = queue.Queue()
    heard: list[np.ndarray] = []
    latencies: list[float] = []
    lock = threading.Lock()
    dimension = len(bounds)
    peers: set[int] = set()  # the other agents whose `ready` this one has heard

    def on_message(sample: Any) -> None:
        msgs = decode(sample.payload.to_bytes(), dimension)
        now = time.time()
        with lock:
            heard.append(msgs)
            latencies.extend(now - msgs["wall"])

    subscribers = [
        session.declare_subscriber(key(run, "uav", "*"), on_message),
        session.declare_subscriber(key(run, "state", uav),
                                   lambda s: states.put(s.payload.to_bytes())),
        session.declare_subscriber(key(run, "stop"), lambda s: states.put(None)),
        # last: a peer that hears this agent's subscription to `ready` knows its `uav` one too
        session.declare_subscriber(key(run, "ready", "*"), lambda s: _add_peer(s, peers, lock)),
    ]
    broadcast = session.declare_publisher(key(run, "uav", uav))
    control = session.declare_publisher(key(run, "control", uav))
    ready = session.declare_publisher(key(run, "ready", uav))
    planner = DecentralisedPlanner(settings, budget, rng, Comms())
    status = 0
    try:
        while True:  # up, and whom it hears: a word sent before the peers' sessions are
            # linked is lost, and nine agents coming up together under load missed some of
            # the first step's words
            with lock:
                heard_peers = np.array(sorted(peers - {uav}), dtype=np.int64)
            ready.put(heard_peers.tobytes())
            try:
                data = states.get(timeout=0.2)
                break
            except queue.Empty:
                continue
        while data is not None:
            state = decode_state(data)
            observation = Observation(
                step=int(state["step"]), positions=state["position"][None],
                targets=state["target"][None], obstacle_centers=state["obstacle_centers"],
                obstacle_radii=state["obstacle_radii"],
                obstacle_velocities=state["obstacle_velocities"],
                obstacle_clearance=state["obstacle_clearance"], limits=limits, bounds=bounds,
                uav_ids=np.array([uav]), velocities=state["velocity"][None])
            if planner.network is None:  # the start the emulator's agents share: the
                # formation, the world's assignment and its obstacles (the opening's)
                agreed = state["targets"] if len(state["targets"]) == len(state["start"]) \
                    else state["start"]  # (not every UAV flies: no targets to agree on)
                planner.start(Observation(
                    step=0, positions=state["start"], targets=agreed,
                    obstacle_centers=state["obstacle_centers"],
                    obstacle_radii=state["obstacle_radii"],
                    obstacle_velocities=state["obstacle_velocities"],
                    obstacle_clearance=state["obstacle_clearance"], limits=limits,
                    bounds=bounds))
            now = observation.step * limits.tau
            others = state["flying"][state["flying"] != uav]
            if observation.step > 0:  # the last step's words, as the emulator delivers them
                # by the next step: on a loaded machine the loopback can lag behind the
                # world's next state
                sent = len(planner.send_offsets(now - limits.tau, limits.tau))
                end = time.monotonic() + WORD_TIMEOUT
                while time.monotonic() < end:
                    with lock:
                        if _heard_all(heard, others, now - limits.tau, now, sent):
                            break
                    time.sleep(0.001)
            with lock:
                msgs = np.concatenate(heard) if heard else None
                heard.clear()
                if msgs is not None:  # a word sent this step (by an agent that planned
                    # first) is heard next step, as the emulator hears it
                    later = msgs["stamp"] >= now - 1e-9
                    if later.any():
                        heard.append(msgs[later])
                    msgs = msgs[~later]
            if msgs is not None:
                mine = msgs[msgs["sender"] != uav]
                planner.take(np.full(len(mine), uav), mine)
            plan, seconds = planner.plan_one(observation, 0, now, others)
            for offset in planner.send_offsets(now, limits.tau):
                out = planner.messages(observation, now, plan.velocities, offset)
                out["wall"] = time.time()
                broadcast.put(encode(out))
            control.put(np.array([observation.step, plan.levels[0], plan.headings[0],
                                  plan.speeds[0], float(plan.feasible), seconds]).tobytes())
            try:
                data = states.get(timeout=START_TIMEOUT)
            except queue.Empty:
                status = 1
                break
        with lock:
            report = np.asarray(latencies, dtype=float)
        session.declare_publisher(key(run, "report", uav)).put(report.tobytes())
        time.sleep(0.2)  # let the report leave before the session closes
    finally:
        for s in subscribers:
            s.undeclare()
        session.close()
    return status


def _add_peer(sample: Any, peers: set[int], lock: threading.Lock) -> None:
    """Note the agent whose `ready/<k>` sample this is."""
    with lock:
        peers.add(int(str(sample.key_expr).rsplit("/", 1)[1]))


def _heard_all(heard: list[np.ndarray], senders: np.ndarray, start: float, end: float,
               count: int) -> bool:
    """Whether `heard` (arrays of messages) holds `count` words stamped in [start, end) s
    from every UAV id in `senders`."""
    if not count or not len(senders):
        return True
    if not heard:
        return False
    msgs = np.concatenate(heard)
    msgs = msgs[(msgs["stamp"] >= start - 1e-9) & (msgs["stamp"] < end - 1e-9)]
    got = np.bincount(msgs["sender"].astype(np.int64),
                      minlength=int(senders.max()) + 1)
    return bool((got[senders.astype(np.int64)] >= count).all())
