"""Score eospp and its peers by the environment's own return: the table a learning agent is
compared against.

    python examples/score_planners.py [--generations 20] [--seeds 5] [--scenarios A,B] [--json]

Every planner installed (eospp, baseline, orca, cbf, capt; the peers need
`pip install "eospp[peers]"`) flies `SwarmEnv` episodes of `obstacle-blocking` and `wind`
for seeds 0..4 as a policy (`eospp.env.planner_policy`); an episode of seed S is the world
of `eospp run --seed S`. The return is the sum of the swarm's rewards (`eospp.env.reward`:
progress to the targets, minus margin violations, collisions and time), the same number a
learner maximises; the per-agent returns of the parallel environment sum to it. eospp and
baseline get `--generations` ES generations per step (a counted budget, so the table is
reproducible); the velocity peers act with the levels nearest their speeds. The row
"expert" is `eospp.env.Expert`: eospp without memory between steps, planning from the
observation rows alone (the labels of imitation learning), with the same budget.
"""

from __future__ import annotations

import argparse
import json
import statistics

import eospp.env
from eospp.optimizers.budget import Budget
from eospp.planners.base import NotApplicable, PlannerUnavailable

PLANNERS = ("eospp", "expert", "baseline", "orca", "cbf", "capt")
SCENARIOS = ("obstacle-blocking", "wind")


def episode(env: eospp.env.SwarmEnv, policy: eospp.env.PlannerPolicy, seed: int) -> dict:
    """One episode; its return, outcome and steps."""
    total, info = eospp.env.run_episode(env, policy, seed)
    return {"return": total, "outcome": info["outcome"], "steps": info["step"]}


def expert_episode(env: eospp.env.SwarmEnv, expert: eospp.env.Expert, seed: int) -> dict:
    """One episode of the expert acting on the observations it is given."""
    rows, info = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        rows, reward, terminated, truncated, info = env.step(expert(rows))
        total += float(reward)
        done = terminated or truncated
    return {"return": total, "outcome": info["outcome"], "steps": info["step"]}


def score(planner: str, scenario: str, seeds: range, budget: Budget) -> list[dict] | str:
    """The episodes of `planner` on `scenario`, or why there are none ("n/a": it does not
    fly the scenario; "not installed")."""
    env = eospp.env.SwarmEnv(scenario)
    if planner == "expert":
        expert = eospp.env.Expert.of(env, budget=budget)
        return [expert_episode(env, expert, seed) for seed in seeds]
    policy = eospp.env.planner_policy(planner, budget)
    try:
        return [episode(env, policy, seed) for seed in seeds]
    except NotApplicable:
        return "n/a"
    except PlannerUnavailable:
        return "not installed"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=20,
                        help="ES generations per step for eospp and baseline (default 20)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS),
                        help="comma-separated scenarios (default: obstacle-blocking,wind)")
    parser.add_argument("--json", action="store_true", help="print every episode as JSON")
    args = parser.parse_args()
    scenarios = tuple(args.scenarios.split(","))
    budget = Budget(generations=args.generations)
    seeds = range(args.seeds)
    results = {(p, s): score(p, s, seeds, budget) for p in PLANNERS for s in scenarios}
    if args.json:
        print(json.dumps([{"planner": p, "scenario": s, "episodes": e}
                          for (p, s), e in results.items()], indent=2))
        return
    print(f"Return per episode, mean ± std over seeds 0..{args.seeds - 1} "
          f"({args.generations} generations per step; success: episodes that arrived)\n")
    print("| planner | " + " | ".join(f"{s} return | {s} success | {s} steps"
                                       for s in scenarios) + " |")
    print("|---|" + "---|---|---|" * len(scenarios))
    for p in PLANNERS:
        cells = []
        for s in scenarios:
            runs = results[(p, s)]
            if isinstance(runs, str):
                cells += [runs, "", ""]
                continue
            returns = [r["return"] for r in runs]
            spread = statistics.stdev(returns) if len(returns) > 1 else 0.0
            wins = sum(r["outcome"] == "success" for r in runs)
            cells += [f"{statistics.mean(returns):.1f} ± {spread:.1f}", f"{wins}/{len(runs)}",
                      f"{statistics.mean(r['steps'] for r in runs):.0f}"]
        print(f"| {p} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
