"""The command line's contract for bad input: one line on stderr, exit status 2."""

from __future__ import annotations

import pytest

from eospp import cli


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eospp: error: ")
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_an_out_folder_below_a_file_is_rejected_before_the_run(tmp_path, capsys, command):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    argv = {"run": ["run", "--scenario", "calm", "--generations", "1"],
            "reproduce": ["reproduce", "--runs", "1", "--generations", "1"]}[command]
    assert cli.main([*argv, "--out", str(blocker / "sub")]) == 2
    assert "--out" in _one_line_error(capsys)


@pytest.mark.parametrize("args, field", [
    (["--budgets", "x"], "--budgets"),
    (["--budgets", "5,0"], "--budgets"),
    (["--presets", "nope"], "--presets"),
    (["--seeds", "0"], "--seeds"),
    (["--runs", "100,-4"], "--runs"),
])
def test_bench_rejects_bad_lists_with_one_line(capsys, args, field):
    assert cli.main(["bench", *args]) == 2
    assert field in _one_line_error(capsys)
