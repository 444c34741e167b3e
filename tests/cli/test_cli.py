"""The command line's contract for bad input: one line on stderr, exit status 2."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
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


def test_output_cut_by_a_closed_pipe_ends_quietly() -> None:
    """`eospp run ... --json | head -c 100`: no error line, no traceback, exit 0."""
    import subprocess
    import sys

    run = subprocess.Popen([sys.executable, "-m", "eospp", "run", "--scenario", "calm",
                            "--generations", "2", "--json"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE)
    head = run.stdout.read(100)  # then close the pipe, as head does
    run.stdout.close()
    err = run.stderr.read().decode()
    assert run.wait(timeout=120) == 0
    assert len(head) == 100 and err == ""


@pytest.mark.parametrize("flag", [["--animate"], ["--export", "csv"]])
def test_options_that_write_files_need_out(capsys, flag):
    assert cli.main(["run", "--scenario", "calm", "--generations", "1", *flag]) == 2
    assert "needs --out" in _one_line_error(capsys)


def test_an_unknown_export_format_is_refused_before_the_run(tmp_path, capsys):
    assert cli.main(["run", "--scenario", "calm", "--generations", "1", "--out",
                     str(tmp_path / "o"), "--export", "csv,kml"]) == 2
    assert "kml" in _one_line_error(capsys)
    assert not (tmp_path / "o" / "trajectory.npz").exists()


def test_run_out_writes_the_replay_animation_and_show_files(tmp_path, capsys):
    from eospp.results.export import read_skyc
    from eospp.scenario import builtin_text

    out = tmp_path / "o"
    toml = tmp_path / "short.toml"
    toml.write_text(builtin_text("calm").replace("max_steps = 500", "max_steps = 8"))
    assert cli.main(["run", str(toml), "--generations", "2", "--out", str(out), "--animate",
                     "--export", "csv,skyc,skybrush-csv,crazyflie"]) == 0
    for name in ("trajectory.npz", "metrics.json", "replay.html", "animation.gif",
                 "show.skyc", "safety.json", "safety.md", "safety.png", "csv/drone_000.csv",
                 "skybrush.zip", "crazyflie/drone_000_0.csv", "crazyflie/fit.json"):
        assert (out / name).is_file(), name
    assert len(read_skyc(out / "show.skyc")["swarm"]["drones"]) == 9
    assert "replay.html" in capsys.readouterr().out
    assert cli.main(["animate", str(out), "--formats", "gif", "--max-frames", "4"]) == 0


def test_run_lights_the_show_with_the_scenario_s_waypoint_colours(tmp_path):
    import numpy as np

    from eospp.results.export import read_skyc, sample_show_colors
    from eospp.results.skybrush import read_skybrush_csv
    from eospp.scenario import builtin_text

    toml = tmp_path / "seq.toml"
    toml.write_text(builtin_text("show-sequence").replace("max_steps = 1500",
                                                          "max_steps = 6"))
    out = tmp_path / "o"
    assert cli.main(["run", str(toml), "--generations", "1", "--out", str(out),
                     "--export", "skyc,skybrush-csv"]) == 0
    zipped = read_skybrush_csv(out / "skybrush.zip")
    assert np.all(zipped.colors == [255, 32, 32])  # the first formation's "#ff2020"
    spec = read_skyc(out / "show.skyc")
    assert np.all(sample_show_colors(spec, zipped.t) == [255, 32, 32])
    page = (out / "replay.html").read_text()
    assert '"target_colors":[255,32,32,' in page and '"lights":' in page


def test_the_progress_line_counts_steps_and_clears_itself() -> None:
    import io

    from eospp.cli.run import StepProgress
    from eospp.world.record import Outcome

    class Step:
        def __init__(self, left: float, outcome=None):
            self.record, self.outcome = {"sum_distance": left}, outcome

    out = io.StringIO()
    progress = StepProgress(500, out)
    progress(Step(200.0))
    progress(Step(12.5, Outcome.SUCCESS))
    assert out.getvalue().split("\r")[-1] == "  step 2/500 · distance left 12.5 m · success"
    progress.close()
    assert out.getvalue().endswith("\r")


def test_no_progress_line_when_stdout_is_not_a_terminal(capsys) -> None:
    assert cli.main(["run", "--scenario", "calm", "--generations", "1"]) == 0
    assert "\r" not in capsys.readouterr().out


def test_a_ctrl_c_inside_a_compiled_module_import_is_an_interruption(monkeypatch, capsys):
    """scipy's HiGHS bindings turn a Ctrl-C during their initialisation into an ImportError
    caused by it: that is an interruption (exit 130), not a crash."""
    def broken_import(argv):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli, "_main", broken_import)
    assert cli.main([]) == 130
    assert capsys.readouterr().err == "eospp: interrupted\n"


def test_an_import_error_of_its_own_is_not_hidden(monkeypatch):
    def broken_import(argv):
        raise ImportError("no module named foo")

    monkeypatch.setattr(cli, "_main", broken_import)
    with pytest.raises(ImportError, match="foo"):
        cli.main([])


def test_a_planner_without_classes_refuses_a_mixed_swarm_in_one_line(capsys):
    assert cli.main(["run", "--scenario", "mixed", "--planner", "capt"]) == 2
    assert "planner 'capt' does not support mixed swarms" in _one_line_error(capsys)


def test_a_2d_only_planner_on_a_3d_scenario_is_one_line(capsys):
    pytest.importorskip("pyrvo")
    assert cli.main(["run", "--scenario", "3d-calm", "--planner", "orca"]) == 2
    assert _one_line_error(capsys) == ("eospp: error: planner 'orca' is 2D only: not "
                                       "applicable to the 3D scenario '3d-calm'\n")


def test_run_3d_writes_the_3d_figure_trajectory_and_metrics(tmp_path, capsys):
    from eospp.results.storage import load_trajectory

    out = tmp_path / "o"
    assert cli.main(["run", "--scenario", "3d-calm", "--planner", "capt", "--out", str(out),
                     "--export", "csv"]) == 0
    printed = capsys.readouterr().out
    assert "success" in printed and "replay.html" in printed
    for name in ("trajectory.npz", "metrics.json", "trajectory.png", "anytime.png",
                 "replay.html", "csv/drone_000.csv"):
        assert (out / name).is_file(), name
    positions = load_trajectory(out / "trajectory.npz")["positions"]
    assert positions.shape[1:] == (27, 3)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["steps"] == len(positions) - 1
    assert metrics["lower_bound_steps"] <= metrics["steps"]
    # the exported z is the flown one, not the 2D hover height
    rows = np.loadtxt(out / "csv" / "drone_000.csv", delimiter=",", skiprows=1)
    assert np.allclose(rows[:, 3], positions[:, 0, 2], atol=1e-3)
    assert rows[0, 3] != rows[-1, 3]
    assert cli.main(["animate", str(out), "--formats", "gif", "--max-frames", "4"]) == 0
    assert (out / "animation.gif").is_file()  # from the top, z as colour


# --- what the messages say -------------------------------------------------------------


def _help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as stop:
        cli.main([*argv, "--help"])
    assert stop.value.code == 0
    return " ".join(capsys.readouterr().out.split())  # argparse's line breaks undone


def test_preset_help_describes_every_preset_and_names_the_real_default(capsys):
    from eospp.planners.settings import PlannerSettings, Preset

    text = _help(capsys, "run")
    assert PlannerSettings().preset == Preset.GUIDED
    assert ("guided (default: geodesic guidance round the obstacles, a 5-step horizon, "
            "makespan-first assignment)") in text
    assert "paper (the paper's ES exactly)" in text and "fast (per-UAV coevolution" in text
    assert "paper's ES (default)" not in text


def test_a_3d_run_writes_the_replay_its_help_promises(tmp_path, capsys):
    text = _help(capsys, "run")
    assert "replay.html (a browser replay; a 3D run from the top" in text
    assert "(2D runs)" not in text
    assert cli.main(["run", "--scenario", "3d-calm", "--generations", "1", "--out",
                     str(tmp_path)]) == 0
    assert "<canvas" in (tmp_path / "replay.html").read_text(encoding="utf-8")
    summary = capsys.readouterr().out
    assert "replay.html" in summary and "lower bound" not in summary
    steps_line = next(x for x in summary.splitlines() if x.startswith("  steps "))
    assert "makespan bound " in steps_line


def test_the_summary_names_each_step_bound_and_says_when_one_was_beaten():
    from eospp.cli.run import _step_bounds

    s = {"makespan_lower_bound": 47, "lower_bound_steps": 53, "steps": 47,
         "outcome": "success"}
    assert _step_bounds(s) == ("makespan bound 47, step bound of the first assignment 53 "
                               "(beaten: the targets were re-assigned)")
    assert _step_bounds({**s, "steps": 60}) == ("makespan bound 47, step bound of the first "
                                                "assignment 53")
    assert _step_bounds({**s, "lower_bound_steps": 47}) == "makespan bound 47"


def test_a_builtin_name_given_as_a_file_suggests_the_scenario_option(capsys, tmp_path,
                                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)  # no file named wind here
    assert cli.main(["run", "wind"]) == 2
    err = _one_line_error(capsys)
    assert "wind: cannot read file" in err and err.endswith("did you mean --scenario wind?\n")
    assert cli.main(["run", "nowhere.toml"]) == 2
    assert "did you mean" not in _one_line_error(capsys)


def test_a_bare_run_says_on_stderr_which_scenario_it_flies(capsys):
    assert cli.main(["run", "--generations", "1", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ("eospp: no scenario given: flying the built-in 'obstacle' "
                            "(eospp scenarios lists them)\n")
    assert json.loads(captured.out)["scenario"] == "obstacle"


def test_counts_in_the_summary_take_the_singular_for_one():
    import dataclasses

    from eospp.cli.run import human_summary
    from eospp.optimizers.budget import Budget
    from eospp.results.metrics import result_summary
    from eospp.results.text import counted
    from eospp.scenario import builtin_scenario
    from eospp.world.loop import run

    assert (counted(1, "step"), counted(0, "step"), counted(2, "UAV")) == (
        "1 step", "0 steps", "2 UAVs")
    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1))
    s = result_summary(run(sc, "eospp", seed=0, budget=Budget(generations=1)))
    s["budget"] = {"seconds": 1e-9}  # every step over it
    text = human_summary(s)
    assert "timeout after 1 step (" in text and ": 1 step over it" in text
    assert "0 infeasible steps" in text


@pytest.mark.parametrize("argv, prefix", [
    (["scenarios", "show", "bogus"], "eospp scenarios show: unknown scenario 'bogus'"),
    (["compare", "--scenarios", "bogus", "--planners", "capt"],
     "--scenarios: unknown scenario 'bogus'"),
    (["run", "--scenario", "bogus"], "--scenario: unknown scenario 'bogus'"),
])
def test_an_unknown_scenario_is_reported_under_the_option_that_named_it(capsys, tmp_path,
                                                                        argv, prefix):
    assert cli.main([*argv, *(["--out", str(tmp_path / "D")] if "compare" in argv else [])]
                    ) == 2
    assert _one_line_error(capsys).startswith(f"eospp: error: {prefix} (built-ins: ")


@pytest.mark.skipif(importlib.util.find_spec("PyFlyt") is None,
                    reason="PyFlyt is not installed: pip install 'eospp[pyflyt]'")
def test_the_pyflyt_plant_prints_nothing_of_pybullet(tmp_path):
    from eospp.scenario import builtin_text

    path = tmp_path / "short.toml"
    path.write_text(builtin_text("calm").replace("max_steps = 500", "max_steps = 3"))
    done = subprocess.run([sys.executable, "-m", "eospp", "run", str(path), "--plant",
                           "pyflyt", "--generations", "1", "--json"], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0
    assert done.stderr == ""  # no build banner, argv or escape codes
    assert json.loads(done.stdout)["plant"] == "pyflyt"


@pytest.mark.parametrize("argv", [["--help"], ["scenarios"], ["scenarios", "show", "nope"],
                                  ["nope"]])
def test_help_listing_and_usage_errors_import_no_numerical_package(argv):
    """`eospp --help`, `eospp scenarios` and bad input answer at once: no numpy, numba,
    scipy or matplotlib is imported for them (benchmarks/cli_latency.py times them)."""
    code = ("import sys\nfrom eospp.cli import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'numba', 'scipy', 'matplotlib') "
            "if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True,
                          text=True, timeout=120)
    assert done.stdout.splitlines()[-1] == "[]", done.stderr
