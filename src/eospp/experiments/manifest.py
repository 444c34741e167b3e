"""manifest.json: what a sweep was, where it ran and how long it took.

`config` is the resolved configuration (scenarios with their planner settings, planners,
runs, root seed, budget); `--resume` refuses to continue a sweep whose config differs in
anything but the number of runs. Each invocation appends a session (start, wall time, runs
done) so a resumed sweep reports its total time.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from eospp.optimizers.budget import Budget
from eospp.scenario import Scenario

MANIFEST = "manifest.json"
_RESUMABLE_DIFFERENCES = ("runs",)  # a resumed sweep may ask for more (or fewer) runs


def budget_mode(budget: Budget | None, scenarios: list[Scenario]) -> dict[str, Any]:
    """How planning steps were bounded, in words and numbers."""
    from eospp.world.registry import default_budget

    used = budget or default_budget(scenarios[0])
    mode: dict[str, Any]
    if used.generations is not None or used.evaluations is not None:
        what = (f"{used.generations} generations" if used.generations is not None
                else f"{used.evaluations} evaluations")
        mode = {"mode": "counted", "description": f"counted: {what} per planning step "
                "(bit-for-bit reproducible)"}
    else:
        assert used.seconds is not None  # a Budget has seconds, generations or evaluations
        mode = {"mode": "wall-clock", "description": f"wall clock: {used.seconds * 1000:g} ms "
                "per planning step (time.perf_counter)"}
    mode.update(seconds=used.seconds, generations=used.generations,
                evaluations=used.evaluations)
    return mode


def sweep_config(scenarios: list[Scenario], planners: list[str], runs: int, root_seed: int,
                 budget: Budget | None, **more: Any) -> dict[str, Any]:
    """The resolved configuration of a sweep (JSON-ready)."""
    return json.loads(json.dumps({
        "scenarios": {s.name: {**asdict(s), "comms": None if s.comms is None
                               else s.comms.table()} for s in scenarios},
        "planners": list(planners),
        "runs": runs,
        "root_seed": root_seed,
        "seeds": "numpy.random.SeedSequence(root_seed).spawn(runs); run k uses child k",
        "budget": budget_mode(budget, scenarios),
        **more,
    }))


def config_difference(old: dict[str, Any], new: dict[str, Any]) -> str | None:
    """The first setting that keeps `new` from continuing the sweep of `old`, or None."""
    for key in sorted(set(old) | set(new)):
        if key in _RESUMABLE_DIFFERENCES:
            continue
        if old.get(key) != new.get(key):
            return key
    return None


def read_manifest(out: str | Path) -> dict[str, Any] | None:
    try:
        return json.loads((Path(out) / MANIFEST).read_text(encoding="utf-8"))
    except (FileNotFoundError, ValueError):
        return None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit() -> dict[str, Any] | None:
    """The commit of the eospp source tree, if it is a git checkout."""
    src = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], check=True,
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain",
                                "--untracked-files=no"], check=True, capture_output=True,
                               text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": head, "modified_files": bool(dirty)}


def versions(extra_modules: tuple[str, ...] = ()) -> dict[str, str]:
    import matplotlib
    import numpy
    import scipy

    import eospp

    out = {"eospp": eospp.__version__, "python": sys.version.split()[0],
           "numpy": numpy.__version__, "scipy": scipy.__version__,
           "matplotlib": matplotlib.__version__}
    for name in extra_modules:
        try:
            module = __import__(name)
            out[name] = getattr(module, "__version__", "?")
        except ImportError:
            pass
    return out


def machine() -> dict[str, Any]:
    from eospp.experiments.executors import available_cores

    return {"cpu_model": cpu_model(), "cpu_count": os.cpu_count(),
            "available_cores": available_cores(), "platform": platform.platform(),
            "hostname": platform.node()}


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def write_manifest(out: str | Path, manifest: dict[str, Any]) -> None:
    from eospp.results.files import atomic_write_json

    atomic_write_json(Path(out) / MANIFEST, manifest)
