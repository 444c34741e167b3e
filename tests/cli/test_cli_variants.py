"""Variants on the command line: `eospp run --planner eospp:paper`, `eospp compare
--planners eospp,eospp:no-es,...`, `eospp planners show eospp`; a bad one is one line,
exit status 2."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from eospp import cli


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eospp: error: ")
    assert "Traceback" not in err
    return err


def test_run_flies_a_variant_and_names_it(capsys) -> None:
    assert cli.main(["run", "--scenario", "swap", "--planner", "eospp:no-es",
                     "--generations", "5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["planner"] == "eospp:no-es" and summary["outcome"] == "success"
    assert summary["mean_generations"] == 0.0


@pytest.mark.parametrize("argv, words", [
    (["run", "--planner", "eospp:horizon=0"], ["--planner", "horizon", "[1, 50]"]),
    (["run", "--planner", "eospp:nope"], ["--planner", "unknown variant 'nope'"]),
    (["run", "--planner", "eospp:mu=80", "--scenario", "swap"],
     ["--planner", "lambda (60) must be >= mu (80)"]),
    (["run", "--planner", "capt:paper"], ["--planner", "'capt' has no [planner] parameters"]),
    (["compare", "--planners", "eospp,eospp:h0", "--out", "OUT"],
     ["--planners", "unknown variant 'h0'"]),
    (["compare", "--planners", "eospp:mu=80", "--scenarios", "swap", "--out", "OUT"],
     ["--planners", "on 'swap'", "mu (80)"]),
])
def test_a_bad_variant_is_one_line_and_exit_2(tmp_path, capsys, argv, words) -> None:
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    assert cli.main(argv) == 2
    err = _one_line_error(capsys)
    for word in words:
        assert word in err
    assert not (tmp_path / "out" / "runs").exists()


def test_planners_show_lists_the_variants_and_the_parameters_with_ranges(capsys) -> None:
    assert cli.main(["planners", "show", "eospp"]) == 0
    out = capsys.readouterr().out
    for line in ("eospp:no-es", "eospp:h1", "eospp:paper", "horizon               integer "
                 "in [1, 50]", "generations           integer in [0, ∞)",
                 "crossover_rate        number in [0, 1]", "fallback              true or "
                 "false"):
        assert line in out
    assert cli.main(["planners", "show", "eospp:h1"]) == 0
    out = capsys.readouterr().out
    assert "eospp with horizon=1" in out and "variant of eospp" in out
    assert cli.main(["planners"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith(
        "variants: eospp:VARIANT, eospp-dec:VARIANT, baseline:VARIANT")


def test_the_parameter_list_in_the_docs_is_the_commands(capsys) -> None:
    """docs/comparison.md quotes `eospp planners show eospp`'s parameter list: it must say
    what the command says (it had kept a default of 2 for yield_spacing, 2.5 in the code,
    and missed five keys)."""
    assert cli.main(["planners", "show", "eospp"]) == 0
    out = capsys.readouterr().out
    listing = out[out.index("parameters ([planner] table"):].split("\n\n")[0].rstrip("\n")
    doc = (Path(__file__).parents[2] / "docs" / "comparison.md").read_text(encoding="utf-8")
    assert listing + "\n" in doc


def test_compare_names_each_variant_in_its_tables(tmp_path, capsys) -> None:
    out = tmp_path / "cmp"
    planners = "eospp,eospp:paper,eospp:no-es,eospp:horizon=2"
    assert cli.main(["compare", "--planners", planners, "--scenarios", "swap", "--runs", "1",
                     "--generations", "2", "--workers", "1", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    with open(out / "comparison.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["planner"] for r in rows] == planners.split(",")
    assert all(f"| swap | {p} |" in table for p in planners.split(","))
    with open(out / "runs.csv") as fh:
        runs = {r["planner"]: r for r in csv.DictReader(fh)}
    assert float(runs["eospp:no-es"]["mean_generations"]) == 0.0
    assert float(runs["eospp"]["mean_generations"]) > 0.0
    assert (out / "comparison.png").stat().st_size > 0
