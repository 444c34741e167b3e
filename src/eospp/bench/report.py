"""`eospp bench --size quick|full`: every part in one run, and its table."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from eospp.bench.common import machine, paper_problem, write_json
from eospp.bench.curve import quality
from eospp.bench.deap_reference import deap_rate
from eospp.bench.scale import scale_run, scale_table, scale_timing
from eospp.bench.throughput import es_rate, fast_rate

SIZES: dict[str, dict[str, Any]] = {
    "quick": dict(generations=600, deap_generations=30, repeats=3, budgets=(2, 5, 20),
                  seeds=3, scenarios=("calm", "obstacle", "obstacle-blocking", "wind"),
                  paper_seeds=1, scale_n=(100, 400, 1000), scale_runs=(), memory=False),
    "full": dict(generations=3000, deap_generations=100, repeats=5,
                 budgets=(1, 2, 5, 10, 20, 50, 200), seeds=30,
                 scenarios=("calm", "obstacle", "obstacle-blocking", "wind"), paper_seeds=10,
                 scale_n=(100, 200, 400, 700, 1000), scale_runs=(100, 400, 1000), memory=True),
}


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
        write_json(out, results)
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
