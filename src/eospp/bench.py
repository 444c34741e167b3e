"""`eospp bench`: throughput, where the time goes, quality at tiny budgets, scale, memory.

Every figure is measured in one run, side by side, and reported as a ratio where a ratio is
the claim; nothing here is a pass/fail test. Time is CPU time of this process
(`time.process_time`), so a shared machine measures what one dedicated core would give;
wall-clock step times come from the simulator's own records. `python -m benchmarks` is the
same command.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from eospp.coevolution import CoevolutionOptimizer
from eospp.es import Budget, ESConfig, MixedIntegerES
from eospp.problem import StepProblem

SIZES = {
    "quick": dict(generations=600, deap_generations=30, repeats=3, budgets=(2, 5, 20),
                  seeds=3, scenarios=("calm", "obstacle", "obstacle-blocking", "wind"),
                  paper_seeds=1, scale_n=(100, 400, 1000), scale_runs=(), memory=False),
    "full": dict(generations=3000, deap_generations=100, repeats=5,
                 budgets=(1, 2, 5, 10, 20, 50, 200), seeds=30,
                 scenarios=("calm", "obstacle", "obstacle-blocking", "wind"), paper_seeds=10,
                 scale_n=(100, 200, 400, 700, 1000), scale_runs=(100, 400, 1000), memory=True),
}


def _clock() -> float:
    return time.process_time()


def paper_problem(n_side: int = 3) -> StepProblem:
    """N = 9 (3 x 3 grid, 2 m) towards the paper's circle, one obstacle near the swarm."""
    from eospp.assignment import assign_targets
    from eospp.scenario import builtin_scenario

    sc = builtin_scenario("obstacle")
    start, targets = sc.start_positions(), sc.target_positions()
    return StepProblem.build(
        start, targets[assign_targets(start, targets)],
        speed_levels=np.asarray(sc.limits.speed_levels), tau=sc.limits.tau,
        d_uav=sc.limits.d_uav, bounds=np.asarray(sc.bounds),
        obstacle_centers=[[33.5, 30.0]], obstacle_radii=[0.5], obstacle_clearance=1.0,
        collision_check="swept")


# --------------------------------------------------------------------------- throughput


def es_rate(problem: StepProblem, generations: int, repeats: int) -> dict:
    """Generations per CPU second of the paper ES, and the split of one generation."""
    es = MixedIntegerES(ESConfig(), n_levels=len(problem.speed_levels))
    rng = np.random.default_rng(0)
    best = 0.0
    for _ in range(repeats):
        t = _clock()
        r = es.minimize(problem, Budget(generations=generations), rng)
        best = max(best, r.nit / (_clock() - t))
    state = r.state
    ask = tell = ev = 0.0
    for _ in range(generations):
        t0 = _clock()
        off = es.ask(state, rng)
        t1 = _clock()
        sc = problem.evaluate(off.levels, off.headings)
        t2 = _clock()
        state = es.tell(state, off, sc)
        t3 = _clock()
        ask, ev, tell = ask + t1 - t0, ev + t2 - t1, tell + t3 - t2
    total = ask + ev + tell
    # The random numbers alone: the same four calls ask makes (MixedIntegerES.draw).
    mu, n = state.parents.levels.shape
    t = _clock()
    for _ in range(generations):
        es.draw(rng, mu, n)
    draws = (_clock() - t) / generations
    # Python/numpy-call overhead: the cost of a generation extrapolated to zero candidates
    # (lambda = mu = 2, same number of numpy calls) against the real one.
    tiny = MixedIntegerES(ESConfig(mu=2, lam=2, tournament_size=2), len(problem.speed_levels))
    t = _clock()
    tiny.minimize(problem, Budget(generations=generations), rng)
    overhead = (_clock() - t) / generations
    return {"generations_per_s": best,
            "split": {"ask_us": 1e6 * ask / generations, "evaluate_us": 1e6 * ev / generations,
                      "tell_us": 1e6 * tell / generations, "draws_us": 1e6 * draws,
                      "draws_share": draws / (total / generations),
                      "evaluate_share": ev / total, "bookkeeping_share": (ask + tell) / total},
            "fixed_cost_us": 1e6 * overhead,
            "fixed_share": min(overhead / (total / generations), 1.0)}


def deap_rate(problem: StepProblem, generations: int) -> float:
    """Generations per CPU second of the same ES written with DEAP, one object a candidate."""
    try:
        from deap import base, creator
    except ImportError:
        return float("nan")
    n, n_levels = problem.size, len(problem.speed_levels)
    if not hasattr(creator, "EosppFitness"):
        creator.create("EosppFitness", base.Fitness, weights=(-1.0, -1.0))  # (violation, f)
        creator.create("EosppIndividual", list, fitness=creator.EosppFitness)
    c = ESConfig()
    rnd = np.random.default_rng(0)
    import random

    random.seed(0)
    gamma, gamma_l = 1 / math.sqrt(2 * n), 1 / math.sqrt(2 * math.sqrt(n))

    def evaluate(ind):
        lv = np.array([ind[4 * i] for i in range(n)])[None, :]
        hd = np.array([ind[4 * i + 1] for i in range(n)])[None, :]
        e = problem.evaluate(lv, hd)
        return float(max(e.violation[0], 0.0)), float(e.log_fitness[0])

    def new():
        ind = creator.EosppIndividual()
        for _ in range(n):
            ind += [random.randrange(n_levels), random.uniform(0, 2 * math.pi), c.zeta0,
                    c.sigma0]
        return ind

    def tournament(pop):
        return min(random.choices(pop, k=c.tournament_size), key=lambda p: p.fitness.values)

    def child(a, b):
        ind = creator.EosppIndividual()
        gs, gz = random.gauss(0, 1), random.gauss(0, 1)
        for i in range(n):
            v = a[4 * i] if random.random() < 0.5 else b[4 * i]
            h = a[4 * i + 1] if random.random() < 0.5 else b[4 * i + 1]
            z = 0.8 * a[4 * i + 2] + 0.2 * b[4 * i + 2]
            s = 0.8 * a[4 * i + 3] + 0.2 * b[4 * i + 3]
            s = min(s * math.exp(gamma * gs + gamma_l * random.gauss(0, 1)), c.sigma_max)
            h = (h + s * random.gauss(0, 1)) % (2 * math.pi)
            z = max(1.0, z * math.exp(gamma * gz + gamma_l * random.gauss(0, 1)))
            q = z / n
            p = max(1 - q / (1 + math.sqrt(1 + q * q)), 1e-12)
            lq = math.log1p(-p)
            g = (math.floor(math.log1p(-random.random()) / lq)
                 - math.floor(math.log1p(-random.random()) / lq))
            k = (v + g) % (2 * (n_levels - 1))
            v = 2 * (n_levels - 1) - k if k > n_levels - 1 else k
            ind += [v, h, z, s]
        return ind

    pop = [new() for _ in range(c.mu)]
    for ind in pop:
        ind.fitness.values = evaluate(ind)
    del rnd
    t = _clock()
    for _ in range(generations):
        off = [child(tournament(pop), tournament(pop)) for _ in range(c.lam)]
        for ind in off:
            ind.fitness.values = evaluate(ind)
        pop = sorted(off, key=lambda p: p.fitness.values)[: c.mu]
    return generations / (_clock() - t)


def fast_rate(problem: StepProblem, generations: int) -> dict:
    """Sweeps (generations) per CPU second of the coevolution optimizer, and candidates/s."""
    opt = CoevolutionOptimizer()
    rng = np.random.default_rng(0)
    t = _clock()
    r = opt.minimize(problem, Budget(generations=generations), rng)
    dt = _clock() - t
    return {"generations_per_s": r.nit / dt, "uav_candidates_per_s": r.nfev / dt}


# --------------------------------------------------------------------------- quality


def quality(scenarios, budgets_ms, seeds: int, paper_seeds: int,
            presets=("fast", "paper"), progress: Path | None = None) -> list[dict]:
    """Budget (CPU ms per step) -> success, steps / lower bound, path / lower bound.

    progress: a JSON file rewritten after every row, so a long curve can be watched and an
    interrupted one keeps what it measured."""
    from eospp.metrics import compute_metrics
    from eospp.scenario import builtin_scenario
    from eospp.simulation import run

    rows = []
    n_of = {"fast": seeds, "paper": paper_seeds}
    for preset in presets:
        n_seeds = n_of[preset]
        for name in scenarios:
            sc = builtin_scenario(name).with_planner(preset=preset)
            for ms in budgets_ms:
                budget = Budget(seconds=ms / 1000.0, cpu_time=True)
                ms_ = [compute_metrics(run(sc, "eospp", seed=s, budget=budget))
                       for s in range(n_seeds)]
                rows.append({
                    "preset": preset, "scenario": name, "budget_ms": ms, "runs": n_seeds,
                    "success": float(np.mean([m.success for m in ms_])),
                    "steps_over_lb": float(np.mean([m.steps / m.lower_bound_steps
                                                    for m in ms_])),
                    "path_over_lb": float(np.mean([m.path_length / m.lower_bound_path_length
                                                   for m in ms_])),
                    "collisions": int(sum(m.outcome == "collision" for m in ms_)),
                    "mean_generations": float(np.mean([m.mean_generations for m in ms_])),
                })
                if progress is not None:
                    progress.write_text(json.dumps(rows, indent=1) + "\n")
    return rows


def run_curve(seeds: int, presets, budgets_ms, out: Path | None) -> list[dict]:
    """Only the quality curve (`eospp bench --part curve`): CPU-time budgets, same seeds
    0..seeds-1 for every preset, scenario and budget."""
    t0 = time.perf_counter()
    rows = quality(("calm", "obstacle", "obstacle-blocking", "wind"), budgets_ms, seeds,
                   seeds, presets, out)
    print(curve_table(rows))
    print(f"\n({time.perf_counter() - t0:.0f} s, machine {machine()})")
    return rows


def curve_table(rows: list[dict]) -> str:
    lines = ["| preset | scenario | budget ms | runs | success | collisions | steps/LB | "
             "path/LB | gens |", "|---|---|---|---|---|---|---|---|---|"]
    for q in rows:
        lines.append(f"| {q['preset']} | {q['scenario']} | {q['budget_ms']} | {q['runs']} | "
                     f"{q['success']:.2f} | {q['collisions']} | {q['steps_over_lb']:.3f} | "
                     f"{q['path_over_lb']:.3f} | {q['mean_generations']:.1f} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- scale


def scale_problem(n: int) -> StepProblem:
    """The first step of a scale scenario of about n UAVs."""
    from eospp.assignment import assign_targets
    from eospp.scenario import Formation

    cols = round(math.sqrt(n))
    rows = math.ceil(n / cols)
    side = 8.0 * max(rows, cols) + 40.0
    c = (side / 2, side / 2)
    start = Formation("grid", center=c, rows=rows, cols=cols, spacing=2.0).positions()
    targets = Formation("grid", center=c, rows=rows, cols=cols, spacing=4.0,
                        rotation=30.0).positions()
    return StepProblem.build(start, targets[assign_targets(start, targets)],
                             speed_levels=np.array([0.0, 0.75, 1.5, 2.0]), tau=0.2, d_uav=1.5,
                             bounds=np.array([[0.0, side], [0.0, side]]))


def scale_timing(ns) -> list[dict]:
    """CPU time of one generation against N: coevolution sweep, paper ES generation, and
    the simulator's executed-separation check."""
    from eospp.simulation import executed_separation

    out = []
    for n in ns:
        pb = scale_problem(n)
        t = _clock()
        r = CoevolutionOptimizer().minimize(pb, Budget(generations=3), np.random.default_rng(0))
        sweep = (_clock() - t) / max(r.nit, 1)
        es = MixedIntegerES()
        t = _clock()
        es.minimize(pb, Budget(generations=5), np.random.default_rng(0))
        gen = (_clock() - t) / 6
        end = pb.positions + 0.4
        t = _clock()
        for _ in range(5):
            executed_separation(pb.positions, end, 3.0)
        sep = (_clock() - t) / 5
        out.append({"n": pb.size, "pairs": len(pb.pair_i), "fast_sweep_ms": 1e3 * sweep,
                    "paper_generation_ms": 1e3 * gen, "executed_separation_ms": 1e3 * sep})
    return out


def scale_run(n: int, cpu_time: bool = False) -> dict:
    """One run of the built-in scale-n in a fresh process: metrics and peak RSS.

    The budget is the scenario's tau (0.2 s) a step, wall clock, or with cpu_time the
    process's CPU time (what a dedicated core would give on a loaded machine)."""
    budget = "None" if not cpu_time else "Budget(seconds=0.2, cpu_time=True)"
    code = (
        "import json, resource; from eospp.scenario import builtin_scenario;"
        "from eospp.simulation import run; from eospp.metrics import compute_metrics;"
        "from eospp.es import Budget;"
        f"r = run(builtin_scenario('scale-{n}'), 'eospp', seed=0, budget={budget});"
        "m = compute_metrics(r).to_dict();"
        "m['peak_rss_mb'] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024;"
        "print(json.dumps(m))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    m = json.loads(done.stdout.strip().splitlines()[-1])
    m["n"] = n
    m["budget"] = "0.2 s CPU" if cpu_time else "0.2 s wall"
    m["steps_over_lb"] = m["steps"] / m["lower_bound_steps"]
    return m


def run_scale(runs, out: Path | None) -> dict:
    """Only the scale part (`eospp bench --part scale`): generation time vs N, then each
    scale run in a fresh process with its peak RSS."""
    t0 = time.perf_counter()
    r: dict = {"machine": machine(), "scale_timing": scale_timing(runs), "scale_runs": []}
    for n in runs:
        for cpu_time in (False, True):
            r["scale_runs"].append(scale_run(n, cpu_time))
            print(scale_table(r).splitlines()[-1], flush=True)
            if out is not None:
                out.write_text(json.dumps(r, indent=1) + "\n")
    r["seconds"] = time.perf_counter() - t0
    print(scale_table(r))
    if out is not None:
        out.write_text(json.dumps(r, indent=1) + "\n")
    return r


def scale_table(r: dict) -> str:
    lines = ["| N | pairs | fast sweep ms | paper generation ms | executed sep. ms |",
             "|---|---|---|---|---|"]
    for s in r["scale_timing"]:
        lines.append(f"| {s['n']} | {s['pairs']} | {s['fast_sweep_ms']:.2f} | "
                     f"{s['paper_generation_ms']:.2f} | {s['executed_separation_ms']:.2f} |")
    if r["scale_runs"]:
        lines += ["", "| scale run | budget a step | outcome | steps / LB | min sep m | "
                      "collisions | plan p50 / p99 / max ms (wall) | peak RSS MB |",
                  "|---|---|---|---|---|---|---|---|"]
        for s in r["scale_runs"]:
            lines.append(f"| scale-{s['n']} | {s['budget']} | {s['outcome']} | {s['steps']} / "
                         f"{s['lower_bound_steps']} = {s['steps_over_lb']:.3f} | "
                         f"{s['min_separation']:.2f} | {int(s['outcome'] == 'collision')} | "
                         f"{s['plan_time_ms_p50']:.0f} / {s['plan_time_ms_p99']:.0f} / "
                         f"{s['plan_time_ms_max']:.0f} | {s['peak_rss_mb']:.0f} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- report


def machine() -> dict:
    return {"python": platform.python_version(), "numpy": np.__version__,
            "platform": platform.platform(), "processor": platform.processor(),
            "cpus": os.cpu_count(), "load_avg": os.getloadavg()}


def run_bench(size: str = "quick", out: Path | None = None) -> dict:
    cfg = SIZES[size]
    t0 = time.perf_counter()
    pb = paper_problem()
    results: dict = {"size": size, "machine": machine(),
                     "command": " ".join(["eospp bench", f"--size {size}"])}
    paper = es_rate(pb, cfg["generations"], cfg["repeats"])
    # The ratio to DEAP from interleaved pairs of measurements (paper block, DEAP block), so
    # a change of load between them moves both: the median of the pair ratios is the claim.
    pairs = [(es_rate(pb, cfg["generations"], 1)["generations_per_s"],
              deap_rate(pb, cfg["deap_generations"])) for _ in range(cfg["repeats"])]
    ratios = sorted(a / b for a, b in pairs)
    deap = float(np.median([b for _, b in pairs]))
    paper2 = {"generations_per_s": float(np.median([a for a, _ in pairs]))}
    results["throughput"] = {
        "paper_es": paper, "paper_es_repeat_gen_per_s": paper2["generations_per_s"],
        "deap_es_gen_per_s": deap, "speedup_vs_deap": ratios[len(ratios) // 2],
        "speedup_vs_deap_pairs": ratios,
        "fast": fast_rate(pb, cfg["generations"] // 3)}
    results["quality"] = quality(cfg["scenarios"], cfg["budgets"], cfg["seeds"],
                                 cfg["paper_seeds"])
    results["scale_timing"] = scale_timing(cfg["scale_n"])
    results["scale_runs"] = [scale_run(n) for n in cfg["scale_runs"]]
    results["seconds"] = time.perf_counter() - t0
    print(table(results))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote {out}")
    return results


def table(r: dict) -> str:
    t = r["throughput"]
    p = t["paper_es"]
    lines = [
        f"# eospp bench ({r['size']}), {r['machine']['cpus']} CPUs, load "
        f"{r['machine']['load_avg'][0]:.1f}; CPU time of one process",
        "",
        "| throughput, N = 9, 1 obstacle, swept, mu 30 / lambda 60 | value |",
        "|---|---|",
        f"| paper ES, generations/s | {p['generations_per_s']:.0f} "
        f"(median of the interleaved blocks {t['paper_es_repeat_gen_per_s']:.0f}) |",
        f"| DEAP ES (same operators), generations/s | {t['deap_es_gen_per_s']:.0f} |",
        f"| speed-up over DEAP (median of {len(t['speedup_vs_deap_pairs'])} interleaved "
        f"pairs; range) | {t['speedup_vs_deap']:.1f}x ({t['speedup_vs_deap_pairs'][0]:.1f}"
        f"-{t['speedup_vs_deap_pairs'][-1]:.1f}) |",
        f"| split: ask / evaluate / tell, us | {p['split']['ask_us']:.0f} / "
        f"{p['split']['evaluate_us']:.0f} / {p['split']['tell_us']:.0f} "
        f"(evaluate {100 * p['split']['evaluate_share']:.0f} %; of ask, numpy's random "
        f"draws {p['split']['draws_us']:.0f} = {100 * p['split']['draws_share']:.0f} % of a "
        "generation) |",
        f"| fixed per-call cost (mu = lambda = 2), us | {p['fixed_cost_us']:.0f} "
        f"({100 * p['fixed_share']:.0f} % of a generation) |",
        f"| fast preset sweeps/s (9 UAVs x 59 candidates) | "
        f"{t['fast']['generations_per_s']:.0f} |",
        "",
        "| preset | scenario | budget ms | runs | success | steps/LB | path/LB | gens |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for q in r["quality"]:
        lines.append(f"| {q['preset']} | {q['scenario']} | {q['budget_ms']} | {q['runs']} | "
                     f"{q['success']:.2f} | {q['steps_over_lb']:.3f} | "
                     f"{q['path_over_lb']:.3f} | {q['mean_generations']:.1f} |")
    lines += ["", scale_table(r)]
    lines.append(f"\n({r['seconds']:.0f} s)")
    return "\n".join(lines)


def _positive_list(text: str) -> tuple[int, ...]:
    """argparse type: a comma-separated list of positive integers, e.g. "1,2,5"."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated positive integers, got {text!r}") from None
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"every value must be > 0, got {text!r}")
    return values


def _preset_list(text: str) -> tuple[str, ...]:
    """argparse type: a comma-separated list of planner presets."""
    from eospp.scenario import PRESETS

    values = tuple(text.split(","))
    unknown = [v for v in values if v not in PRESETS]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"unknown preset {unknown[0]!r} (choose from {', '.join(PRESETS)})")
    return values


def add_parser(sub) -> None:
    """Register `eospp bench` on the CLI's subparsers."""
    from eospp.cli import _positive_int

    p = sub.add_parser("bench", help="speed, quality at tiny budgets, scale (docs/performance.md)")
    p.add_argument("--size", choices=tuple(SIZES), default="quick")
    p.add_argument("--out", metavar="FILE.json", help="write the results as JSON")
    p.add_argument("--part", choices=("all", "curve", "scale"), default="all",
                   help="curve: only the budget curve; scale: only generation time vs N "
                        "and the scale runs with peak RSS (each in a fresh process)")
    p.add_argument("--seeds", type=_positive_int, default=10,
                   help="seeds per cell of --part curve")
    p.add_argument("--presets", type=_preset_list, default=("paper", "fast"),
                   help="presets of --part curve (comma-separated)")
    p.add_argument("--budgets", type=_positive_list, default=(1, 2, 5, 10, 20, 50, 200),
                   help="CPU ms per step of --part curve (comma-separated)")
    p.add_argument("--runs", type=_positive_list, default=(100, 400, 1000),
                   help="scale runs of --part scale (comma-separated swarm sizes)")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else None
    if args.part == "curve":
        run_curve(args.seeds, args.presets, args.budgets, out)
    elif args.part == "scale":
        run_scale(args.runs, out)
    else:
        run_bench(args.size, out)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    sub = parser.add_subparsers(dest="command", required=False)
    add_parser(sub)
    args = parser.parse_args(["bench", *(argv if argv is not None else sys.argv[1:])])
    return cmd_bench(args)


__all__ = ["add_parser", "main", "run_bench"]

