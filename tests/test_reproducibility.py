"""A seed's trajectory does not depend on the CPU it is flown on.

The golden cases of the paper preset, and short counted-budget runs of the default planner
in 2D and 3D, are flown again in subprocesses with each source of CPU-dependent arithmetic
restricted to its baseline: numpy's SIMD dispatch (`NPY_DISABLE_CPU_FEATURES`, every
dispatch target this CPU has beyond the baseline), numba's target CPU (`NUMBA_CPU_NAME=
generic`, compiled afresh into a temporary cache), the C library's FMA and AVX variants
(`GLIBC_TUNABLES`) and OpenBLAS's kernels (`OPENBLAS_CORETYPE`). Every run must give the
golden file's trajectory (paper preset) or the unrestricted run's (default planner), bit
for bit. On a CPU with nothing beyond numpy's baseline, the numpy setting says so and is
skipped. docs/reproduction.md states the promise these tests stand for.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario
from eospp.world.loop import run

TESTS = Path(__file__).parent
DEFAULT_CASES = (  # (scenario, seed, generations per step, steps): the default planner
    ("corridor", 0, 10, 40),
    ("obstacle-blocking", 1, 20, 30),
    ("3d-calm", 2, 10, 20),
)
FIELDS = ("positions", "levels", "headings", "generations", "evaluations", "feasible")


def _default_record(name: str, seed: int, generations: int, steps: int) -> dict:
    scenario = builtin_scenario(name)
    scenario = dataclasses.replace(scenario, run=dataclasses.replace(scenario.run,
                                                                     max_steps=steps))
    result = run(scenario, "eospp", seed=seed, budget=Budget(generations=generations))
    return {field: getattr(result, field).tolist() for field in FIELDS}


def flights() -> dict:
    """The golden cases and the default-planner cases, each a record of FIELDS."""
    sys.path.insert(0, str(TESTS))
    from test_golden import CASES, _key, _record

    out = {"golden/" + _key(case): _record(*case) for case in CASES}
    out.update({"default/" + "/".join(map(str, case)): _default_record(*case)
                for case in DEFAULT_CASES})
    return out


def _numpy_features_beyond_baseline() -> list[str]:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def _fly(env: dict[str, str]) -> dict:
    """flights() in a fresh interpreter with env added to this one's environment."""
    program = (f"import json, sys; sys.path.insert(0, {str(TESTS)!r}); "
               "from test_reproducibility import flights; print(json.dumps(flights()))")
    done = subprocess.run([sys.executable, "-c", program], env={**os.environ, **env},
                          capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def reference() -> dict:
    """The golden file's paper-preset records; the default planner's, flown here."""
    golden = json.loads((TESTS / "golden" / "paper_trajectories.json").read_text())
    out = {"golden/" + key: value for key, value in golden.items()}
    out.update({"default/" + "/".join(map(str, case)): _default_record(*case)
                for case in DEFAULT_CASES})
    return out


def _settings(tmp: Path) -> dict[str, dict[str, str] | str]:
    features = _numpy_features_beyond_baseline()
    numpy_baseline = {"NPY_DISABLE_CPU_FEATURES": " ".join(features)}
    return {
        "numpy-baseline": numpy_baseline if features else
        "this CPU has no numpy dispatch target beyond the baseline: nothing to vary",
        "libm-and-blas-baseline": {
            "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX2,-FMA,-FMA4,-AVX",
            "OPENBLAS_CORETYPE": "Prescott"},
        "numba-generic": {"NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp),
                          **(numpy_baseline if features else {})},
    }


@pytest.mark.parametrize("setting", ["numpy-baseline", "libm-and-blas-baseline",
                                     "numba-generic"])
def test_trajectories_are_the_same_whatever_the_cpu_features(setting: str, reference: dict,
                                                             tmp_path: Path) -> None:
    env = _settings(tmp_path)[setting]
    if isinstance(env, str):
        pytest.skip(env)
    got = _fly(env)
    assert sorted(got) == sorted(reference)
    for key, want in reference.items():
        for field in FIELDS:
            assert got[key][field] == want[field], f"{key}: {field} differs under {setting}"
