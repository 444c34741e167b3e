"""The layout of docs/architecture.md holds: one-way layers, no import cycle, every module
importable first in a fresh interpreter, and nothing outside the command line imports it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import eospp

PACKAGE = Path(eospp.__file__).parent
ROOT = Path(__file__).resolve().parents[1]


def _modules() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts[-1] != "__main__":
            names.append(".".join(parts))
    return names


def test_the_layer_contract_is_kept() -> None:
    """`lint-imports` (the contract in pyproject.toml) passes."""
    pytest.importorskip("importlinter", reason='pip install "eospp[test]"')
    script = Path(sys.executable).with_name("lint-imports")
    command = [str(script)] if script.exists() else ["lint-imports"]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:]


def test_no_module_imports_another_that_imports_it_back() -> None:
    grimp = pytest.importorskip("grimp", reason='pip install "eospp[test]"')
    graph = grimp.build_graph("eospp")
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles: list[list[str]] = []

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for imported in sorted(graph.find_modules_directly_imported_by(module)):
            if state.get(imported) == 1:
                cycles.append([*path[path.index(imported):], imported])
            elif imported not in state:
                visit(imported, [*path, imported])
        state[module] = 2

    for module in sorted(graph.modules):
        if module not in state:
            visit(module, [module])
    assert cycles == []


# Each eospp module is imported first in a process of its own: a child forked from one that
# has imported only the third-party libraries (numpy, scipy, numba, matplotlib), so the
# import order inside eospp is the module's own, as in a fresh interpreter, without paying
# numpy's and numba's start-up for every module. As many children at once as the process
# has cores (the slowest test of the suite, 90 s on 2 cores one at a time).
FORKED_IMPORTS = """
import json, os, sys
import numpy, scipy.optimize, scipy.sparse, scipy.spatial, numba, matplotlib.figure
cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
failed, running = [], {}
def reap():
    pid, status = os.wait()
    module = running.pop(pid)
    if status:
        failed.append(module)
for module in json.loads(sys.argv[1]):
    if len(running) >= max(1, cores or 1):
        reap()
    pid = os.fork()
    if pid == 0:
        try:
            __import__(module)
        except BaseException as exc:
            print(f"{module}: {type(exc).__name__}: {exc}", flush=True)
            os._exit(1)
        os._exit(0)
    running[pid] = module
while running:
    reap()
print(json.dumps(sorted(failed)))
"""


def test_every_module_imports_first_in_a_fresh_interpreter() -> None:
    import json

    if not hasattr(os, "fork"):
        pytest.skip("needs os.fork")
    done = subprocess.run([sys.executable, "-c", FORKED_IMPORTS, json.dumps(_modules())],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr[-2000:]
    failed = json.loads(done.stdout.strip().splitlines()[-1])
    assert failed == [], done.stdout


def test_one_module_imports_alone_in_a_brand_new_interpreter() -> None:
    """The fork above shares the third-party imports; this one shares nothing."""
    done = subprocess.run([sys.executable, "-c", "import eospp.planners.disturbance"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_the_module_list_covers_the_package() -> None:
    modules = _modules()
    assert {"eospp", "eospp.cli", "eospp.world.loop", "eospp.geometry.deb"} <= set(modules)
    assert len(modules) > 50


# Drawing and the DEAP reference implementation may use numpy's and the C library's own
# functions: nothing they compute reaches a trajectory or a recorded metric.
CPU_DEPENDENT_ALLOWED = {"results/figures.py", "bench/deap_reference.py"}
CPU_DEPENDENT = re.compile(
    r"\bnp\.(exp|expm1|exp2|log|log1p|log2|log10|sin|cos|tan|arcsin|arccos|arctan|arctan2"
    r"|sinh|cosh|tanh|logaddexp|power|cbrt)\(|\bmath\.(exp|expm1|log|log1p|log2|log10|sin"
    r"|cos|tan|asin|acos|atan|atan2|pow)\(")


def test_trajectories_use_only_functions_that_are_the_same_on_every_cpu() -> None:
    """numpy's SIMD kernels and the C library's FMA variants of these functions are chosen
    by the CPU and differ in the last bit; eospp.portable's are the same everywhere
    (tests/test_reproducibility.py). Constants computed once at import (math.log of a
    literal) are allowed where the result is rounded to an integer."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in CPU_DEPENDENT_ALLOWED:
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if CPU_DEPENDENT.search(line) and "SEARCH_ITERATIONS = math.ceil" not in line:
                found.append(f"{rel}:{number}: {line.strip()}")
    assert not found, "\n".join(found)
