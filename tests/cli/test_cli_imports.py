"""Bad input answers at once: the command line refuses it before importing numpy, scipy,
numba or matplotlib (benchmarks/cli_latency.py measures the wall time)."""

from __future__ import annotations

import json
import subprocess
import sys

BAD_INPUT = [
    ["run", "--planner", "bogus"],
    ["run", "--planner", "eospp:horizon=0"],
    ["run", "--planner", "orca:paper"],
    ["run", "--scenario", "nope"],
    ["run", "nope.toml"],
    ["run", "--export", "bogus", "--out", "OUT"],
    ["run", "--animate"],
    ["run", "--seed", "-1"],
    ["compare", "--planners", "bogus"],
    ["compare", "--planners", "eospp:nope"],
    ["compare", "--scenarios", "nope"],
    ["compare", "--scenarios", "nope.toml"],
    ["compare", "--sizes", "x"],
    ["compare", "--table", "pdf"],
    ["compare", "--runs", "0"],
    ["reproduce", "--runs", "0"],
    ["planners", "show", "bogus"],
    ["scenarios", "show", "nope"],
]

# Each argv in a fresh interpreter: its exit status, its stderr lines and the numerical
# packages imported by then.
PROBE = """
import contextlib, io, json, sys
from eospp.cli import main
err = io.StringIO()
with contextlib.redirect_stderr(err):
    code = main(json.loads(sys.argv[1]))
heavy = sorted({m.split('.')[0] for m in sys.modules} & {'numpy', 'scipy', 'numba',
                                                          'matplotlib'})
print(json.dumps([code, err.getvalue().splitlines(), heavy]))
"""


def test_bad_input_is_refused_before_any_numerical_package_is_imported(tmp_path) -> None:
    for argv in BAD_INPUT:
        argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
        done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(argv)],
                              capture_output=True, text=True, check=True, cwd=tmp_path)
        code, lines, heavy = json.loads(done.stdout)
        errors = [x for x in lines if x.startswith("eospp: error: ")]
        assert code == 2 and len(errors) == 1, (argv, lines)
        assert heavy == [], (argv, heavy)
