"""Environment speed without a planner: agent-steps per second with random actions.

    python benchmarks/env_speed.py [--seconds 5] [--json]

For N = 9 (`obstacle-blocking`) and N = 1,000 (`scale-1000`), in both environments
(`SwarmEnv`, one agent; the PettingZoo parallel env, one agent per UAV). Random actions
(uniform level and heading, drawn beforehand with numpy, so the policy costs nothing) crash
a swarm within a few steps, so episodes are short and resets frequent; the table reports
the step rate (time inside `step`, what a learner pays per transition) and the rate with
resets included (each reset instantiates the world and assigns the targets: at N = 1,000 a
1000 × 1000 Hungarian assignment). The bar: >= 10,000 agent-steps/s at N = 9 and
>= 100,000 at N = 1,000.

Frames: `render()` in "rgb_array" mode at N = 9 (`obstacle-blocking`, 2D) and N = 27
(`3d-city`, seen from above), one frame per step of an episode the `eospp` planner flies
(3 generations a step, not timed); the bar is <= 20 ms a frame at N = 9.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import eospp.env

CASES = (("obstacle-blocking", 9), ("scale-1000", 1000))


def _random_actions(rng: np.random.Generator, n: int, levels: int, count: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    return (rng.integers(levels, size=(count, n)),
            rng.uniform(0.0, 2.0 * np.pi, size=(count, n)))


def measure(scenario: str, kind: str, seconds: float, seed: int = 0) -> dict:
    """Fly random actions for about `seconds` of stepping; returns the rates."""
    env = (eospp.env.SwarmEnv(scenario, render_mode=None) if kind == "swarm"
           else eospp.env.parallel_env(scenario, render_mode=None))
    core = env.core
    n, n_levels = core.size, core.n_levels
    rng = np.random.default_rng(seed)
    step_time = reset_time = 0.0
    agent_steps = steps = episodes = 0
    while step_time < seconds:
        t0 = time.perf_counter()
        env.reset(seed=episodes)
        reset_time += time.perf_counter() - t0
        episodes += 1
        levels, headings = _random_actions(rng, n, n_levels, core.scenario.run.max_steps)
        for k in range(len(levels)):
            if kind == "swarm":
                action = {"level": levels[k], "heading": headings[k]}
                live = int(core.world.active.sum())
            else:
                action = {a: {"level": levels[k, i], "heading": headings[k, i:i + 1]}
                          for i, a in enumerate(env.possible_agents) if a in env.agents}
                live = len(env.agents)
            t0 = time.perf_counter()
            out = env.step(action)
            step_time += time.perf_counter() - t0
            agent_steps += live
            steps += 1
            done = (out[2] or out[3]) if kind == "swarm" else not env.agents
            if done:
                break
    return {"scenario": scenario, "n": n, "env": kind, "episodes": episodes, "steps": steps,
            "mean_episode_steps": steps / episodes,
            "agent_steps_per_s": agent_steps / step_time,
            "agent_steps_per_s_with_resets": agent_steps / (step_time + reset_time),
            "reset_ms": 1e3 * reset_time / episodes, "step_ms": 1e3 * step_time / steps}


FRAME_CASES = ("obstacle-blocking", "3d-city")


def measure_frames(scenario: str, steps: int = 60) -> dict:
    """Milliseconds per `render()` over one episode's first `steps` steps (the first frame,
    which draws the still background once, counted apart)."""
    from eospp.optimizers.budget import Budget

    env = eospp.env.SwarmEnv(scenario, render_mode="rgb_array", max_steps=steps)
    policy = eospp.env.planner_policy("eospp", Budget(generations=3))
    env.reset(seed=0)
    t0 = time.perf_counter()
    env.render()
    first = time.perf_counter() - t0
    times, done = [], False
    while not done:
        done = any(env.step(policy(env))[2:4])
        t0 = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - t0)
    return {"scenario": scenario, "n": env.core.size, "frames": len(times),
            "first_ms": 1e3 * first, "frame_ms": 1e3 * float(np.mean(times)),
            "frame_max_ms": 1e3 * float(np.max(times))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0,
                        help="stepping time per case (default 5)")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args()
    rows = [measure(sc, kind, args.seconds) for sc, _ in CASES for kind in ("swarm", "parallel")]
    frames = [measure_frames(sc) for sc in FRAME_CASES]
    if args.json:
        print(json.dumps({"steps": rows, "frames": frames}, indent=2))
        return
    print("| scenario | N | env | agent-steps/s (step) | with resets | step (ms) | reset (ms) "
          "| mean episode (steps) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['n']} | {r['env']} | {r['agent_steps_per_s']:,.0f} | "
              f"{r['agent_steps_per_s_with_resets']:,.0f} | {r['step_ms']:.3f} | "
              f"{r['reset_ms']:.1f} | {r['mean_episode_steps']:.1f} |")
    print("\n| scenario | N | frames | first frame (ms) | frame (ms, mean) | frame (ms, max) |")
    print("|---|---|---|---|---|---|")
    for f in frames:
        print(f"| {f['scenario']} | {f['n']} | {f['frames']} | {f['first_ms']:.1f} | "
              f"{f['frame_ms']:.2f} | {f['frame_max_ms']:.2f} |")


if __name__ == "__main__":
    main()
