"""Hostile inputs and hostile environments (issue 15): no hang, no orphan, no traceback, on
time at any size. One test (or one parametrised test) per row of the issue's table, in its
order; docs/robustness.md ("Hostile inputs") maps each row to its test. Signals and orphans
are real subprocesses; deadlines are checked with counted or fake clocks, never timed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import eospp
from eospp import cli
from eospp.cli.options import terminal_safe
from eospp.experiments.executors import available_cores
from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.eospp import EOSPPPlanner, deadline_warning
from eospp.planners.fast import FastPlanner
from eospp.planners.settings import PlannerSettings
from eospp.problem.dynamics import Dynamics
from eospp.problem.step import MAX_PAIRS_PER_UAV, StepProblem, TooManyPairs, packing_pairs
from eospp.results.files import atomic_write_bytes
from eospp.results.storage import load_trajectory
from eospp.scenario import (
    Obstacle,
    UAVClass,
    Wind,
    builtin_names,
    builtin_scenario,
    builtin_text,
    parse_scenario,
)

ENV = {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}
EOSPP = [sys.executable, "-m", "eospp"]
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads /proc; PR_SET_PDEATHSIG is Linux's")


def _grid(n: int, spacing: float = 2.0) -> np.ndarray:
    side = math.ceil(math.sqrt(n))
    cells = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    return 10.0 + spacing * cells.astype(float)


# ------------------------------------------------------------- Budget(seconds=nan) ...


@pytest.mark.parametrize(("field", "value"), [("seconds", math.nan), ("seconds", math.inf),
                                              ("generations", math.nan)])
def test_a_nan_or_infinite_budget_is_refused_naming_the_field(field: str, value: float
                                                              ) -> None:
    with pytest.raises(ValueError, match=f"Budget.{field}"):
        eospp.plan([[1.0, 1.0]], [[2.0, 2.0]], budget=Budget(**{field: value}))


# ------------------------------------------------------- a sweep killed: no orphan


def _children(pid: int) -> set[int]:
    """Every live descendant of `pid` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        if stat.rsplit(")", 1)[1].split()[0] != "Z":  # a zombie has ended
            alive.add(pid)
    return alive


@linux_only
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_sweep_killed_takes_its_workers_with_it_and_resume_continues(
        tmp_path: Path, how: signal.Signals) -> None:
    out = tmp_path / "rep"
    command = [*EOSPP, "reproduce", "--runs", "1", "--generations", "5", "--workers", "2",
               "--out", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV)
    try:
        deadline = time.monotonic() + 60
        # the workers (two, or the cores there are: --workers is capped) and the resource
        # tracker
        while len(kids := _children(proc.pid)) < min(2, available_cores()) + 1:
            assert proc.poll() is None, "reproduce ended before its workers started"
            assert time.monotonic() < deadline, "the workers never started"
            time.sleep(0.05)
        time.sleep(0.5)  # into the first runs
        kids = _children(proc.pid)
        proc.send_signal(how)
        # The pipes close only once every process holding them (workers, resource tracker)
        # has ended: an orphan would make this wait time out.
        _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    end = time.monotonic() + 10
    while _alive(kids) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(kids)
    if how == signal.SIGTERM:
        assert proc.returncode == 143, stderr[-2000:]
        assert "Traceback" not in stderr
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["status"] == "interrupted"
    else:
        assert proc.returncode == -signal.SIGKILL
    done = subprocess.run([*command, "--resume"], capture_output=True, text=True, env=ENV,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert len(list((out / "runs").glob("*.json"))) == 3 * 2


# ------------------------------------------------------------------ deadline at any N


def _observation(positions: np.ndarray, targets: np.ndarray | None = None,
                 bounds: list[list[float]] | None = None) -> Observation:
    targets = positions + 3.0 if targets is None else targets
    return Observation(step=0, positions=positions, targets=targets,
                       obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                       obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=np.zeros(0),
                       limits=Limits(), bounds=bounds or [[0.0, 200.0], [0.0, 200.0]])


def test_two_thousand_colocated_uavs_hover_without_listing_their_two_million_pairs(
        monkeypatch) -> None:
    from scipy.spatial import cKDTree

    class Refusing(cKDTree):
        def query_pairs(self, *args, **kwargs):
            raise AssertionError("the pair list of a crowded step was built")

    monkeypatch.setattr("eospp.problem.step.cKDTree", Refusing)
    positions = np.full((2000, 2), 50.0)
    plan = eospp.plan(positions, positions + 5.0, bounds=[[0, 100], [0, 100]],
                      budget=Budget(generations=10))
    assert (plan.levels == 0).all() and (plan.speeds == 0.0).all()
    assert plan.feasible is False  # they already violate separation: hover is safe, not legal
    assert plan.message.startswith("crowded")


def test_a_capped_swarm_that_keeps_its_margins_hovers_feasibly() -> None:
    # d_uav far below the pair radius: a legal swarm with more pairs than the cap; hover
    # is judged on the pairs within d_uav only, and they all keep it.
    positions = _grid(400, spacing=0.3)
    obs = dataclasses.replace(_observation(positions),
                              limits=Limits(d_uav=0.25, d_obs=0.1))
    planner = EOSPPPlanner(PlannerSettings(), Budget(generations=2), np.random.default_rng(0))
    plan = planner.plan(obs)
    assert plan.message.startswith("crowded") and plan.feasible is True
    assert (plan.levels == 0).all()


def test_the_pair_cap_never_stops_a_legal_swarm_at_the_papers_limits() -> None:
    lim = Limits()
    radius = lim.d_uav + 1.0 + 2.0 * lim.s_max * lim.tau  # StepProblem.build's pair radius
    assert packing_pairs(2000, radius, lim.d_uav) <= MAX_PAIRS_PER_UAV * 2000
    densest = _grid(2000, spacing=lim.d_uav)  # every pair at least d_uav apart
    problem = StepProblem.build(densest, densest + 1.0, speed_levels=np.array(lim.speed_levels),
                                tau=lim.tau, d_uav=lim.d_uav,
                                bounds=np.array([[0.0, 200.0], [0.0, 200.0]]),
                                max_pairs=MAX_PAIRS_PER_UAV * 2000)
    assert 0 < len(problem.pair_i) <= packing_pairs(2000, radius, lim.d_uav)
    with pytest.raises(TooManyPairs):
        StepProblem.build(np.zeros((100, 2)), np.ones((100, 2)), speed_levels=np.ones(1),
                          tau=0.2, d_uav=1.5, bounds=np.array([[-1.0, 2.0], [-1.0, 2.0]]),
                          max_pairs=100)


def test_a_deadline_passed_while_building_the_step_skips_the_es(monkeypatch, fake_clock
                                                                 ) -> None:
    clock = fake_clock(1.0)  # every reading "takes" a second: the 0.5 s budget is gone
    monkeypatch.setattr(Budget, "clock", lambda self: clock)
    planner = EOSPPPlanner(PlannerSettings(), Budget(seconds=0.5), np.random.default_rng(0))
    called = []
    monkeypatch.setattr(planner.stages, "optimize", lambda *a: called.append(a))
    positions = _grid(9)
    plan = planner.plan(_observation(positions, positions + 0.3))
    assert not called
    assert plan.generations == 0 and "no time left for the ES" in plan.message
    assert plan.feasible  # the fixed safe set (straight towards the targets) holds


def test_the_es_drops_a_generation_whose_draw_ran_past_the_deadline(paper_problem, rng,
                                                                     fake_clock) -> None:
    from eospp.optimizers.es import MixedIntegerES

    es = MixedIntegerES()
    evaluated = []

    class Counted:
        size = paper_problem.size

        def evaluate(self, levels, headings):
            evaluated.append(len(levels))
            return paper_problem.evaluate(levels, headings)

    ask = es.ask
    clock = fake_clock(0.0)

    def slow_ask(state, rng):
        clock.now += 10.0  # the draw takes 10 s of a 5 s budget
        return ask(state, rng)

    es.ask = slow_ask
    result = es.minimize(Counted(), Budget(seconds=5.0), rng, deadline=Deadline(clock, 5.0))
    assert result.message == "seconds" and result.nit == 0
    assert evaluated == [30]  # the initial population only; the late offspring were dropped


def test_the_coevolution_stops_between_colour_classes_at_the_deadline(rng, fake_clock) -> None:
    from eospp.optimizers.coevolution import CoevolutionOptimizer

    positions = _grid(200)
    problem = EOSPPPlanner(PlannerSettings(), Budget(generations=1), rng).problem(
        _observation(positions))
    clock = fake_clock(1e-3)  # each reading 1 ms later; a 30 ms budget
    result = CoevolutionOptimizer().minimize(problem, Budget(seconds=0.03), rng,
                                             deadline=Deadline(clock, 0.03))
    assert result.message == "seconds"
    assert clock.now < 0.03 + 0.02  # stopped within a few readings of the deadline


def test_a_swarm_beyond_the_measured_size_is_told_at_set_up() -> None:
    assert deadline_warning(2000, Budget(seconds=0.02)) is None
    assert deadline_warning(20_000, Budget(generations=5)) is None
    assert "20000 UAVs" in deadline_warning(20_000, Budget(seconds=0.02))


# ------------------------------------------------------------- scenario files


@pytest.mark.parametrize("value", ["[" * 500 + "]" * 500, "{a=" * 3000 + "1" + "}" * 3000])
def test_a_deeply_nested_scenario_file_is_one_line_and_exit_2(tmp_path: Path, capsys,
                                                              value: str) -> None:
    path = tmp_path / "deep.toml"
    path.write_text(f'name = "deep"\nfoo = {value}\n')
    assert cli.main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "nested too deeply" in err and "Traceback" not in err and err.count("\n") == 1


def test_a_device_or_a_huge_sparse_file_is_refused_before_it_is_read(tmp_path: Path,
                                                                     capsys) -> None:
    assert cli.main(["run", "/dev/zero"]) == 2
    assert "not a regular file" in capsys.readouterr().err
    sparse = tmp_path / "huge.toml"
    with open(sparse, "wb") as fh:
        fh.truncate(10 * 2**30)  # 10 GB, no blocks written
    assert cli.main(["run", str(sparse)]) == 2
    assert "16 MB" in capsys.readouterr().err


def test_a_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    from eospp.scenario import builtin_text, load_scenario

    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + builtin_text("calm").encode())
    assert load_scenario(path).name == "calm"
    assert parse_scenario("\ufeff" + builtin_text("calm")).name == "calm"


# ------------------------------------------------------------- SIGTERM to eospp run


def _terminated_after(signalled: Callable[..., int], command: list[str], steps: int,
                      tmp_path: Path, twice: bool = False, again_when: Path | None = None
                      ) -> tuple[int, str]:
    """`command` (an `eospp run`) sent SIGTERM once its progress line says `steps` steps are
    done (`signalled`: the `signalled_at_step` fixture; `twice`: a second SIGTERM 0.2 s
    later, during the clean-up; `again_when`: a second one as soon as that file exists);
    its exit status and stderr."""
    def again(proc: subprocess.Popen, read: Callable[[], None]) -> None:
        if twice:
            time.sleep(0.2)
            proc.send_signal(signal.SIGTERM)
        while again_when is not None:
            assert proc.poll() is None, f"ended before {again_when.name} was written"
            if again_when.exists():
                proc.send_signal(signal.SIGTERM)
                break
            read()

    code = signalled(command, steps, signal.SIGTERM, tmp_path / "stderr.txt", env=ENV,
                     then=again)
    return code, (tmp_path / "stderr.txt").read_text()


def test_sigterm_during_a_run_writes_the_record_and_exits_143(tmp_path: Path,
                                                              signalled_at_step) -> None:
    out = tmp_path / "out"
    code, stderr = _terminated_after(
        signalled_at_step, [*EOSPP, "run", "--scenario", "obstacle", "--budget-ms", "100",
                            "--out", str(out)], 3, tmp_path)
    assert code == 143, stderr[-2000:]
    assert "Traceback" not in stderr
    assert sorted(p.name for p in out.iterdir()) == ["anytime.png", "metrics.json",
                                                     "replay.html", "trajectory.npz",
                                                     "trajectory.png"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["steps"] >= 3
    assert len(load_trajectory(out / "trajectory.npz")["levels"]) == metrics["steps"]


# ------------------------------------------------------------- a swarm on its targets

ON_TARGETS = """
name = "on-targets"
[swarm]
start  = { kind = "grid", rows = 4, cols = 4, spacing = 2.0, center = [30.0, 30.0] }
target = { kind = "grid", rows = 4, cols = 4, spacing = 2.0, center = [30.0, 30.0] }
"""


@pytest.mark.parametrize("generations", [1, 5, 10])
def test_a_swarm_that_starts_on_its_targets_hovers_and_succeeds_at_step_1(
        generations: int) -> None:
    # With the fast preset (hover and straight-at-goal are always candidates). The paper
    # preset keeps its uniform random initial population bit for bit (SPEC §2) and may fly
    # away from the targets: docs/decisions.md.
    from eospp.world.loop import run

    sc = parse_scenario(ON_TARGETS).with_planner(preset="fast")
    result = run(sc, seed=0, budget=Budget(generations=generations))
    assert result.outcome == "success" and result.steps == 1
    assert (result.levels[0] == 0).all()


@pytest.mark.parametrize("spacing", [1.6, 2.0, 3.0])
@pytest.mark.parametrize("generations", [1, 10])
def test_the_default_planner_keeps_a_swarm_on_its_targets_whatever_their_spacing(
        spacing: float, generations: int) -> None:
    # The filling expands tight target formations (gaps below 2 d_uav = 3 m): a formation
    # the swarm already holds has nothing to expand for.
    from eospp.world.loop import run

    sc = parse_scenario(ON_TARGETS.replace("spacing = 2.0", f"spacing = {spacing}"))
    assert sc.planner.preset == "guided"
    result = run(sc, seed=0, budget=Budget(generations=generations))
    assert result.outcome == "success" and result.steps == 1
    assert (result.levels[0] == 0).all()


# ------------------------------------------------------------- resume trusts nothing


def _tiny_sweep(tmp_path: Path):
    from eospp.experiments.runner import Sweep, make_specs

    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3))
    specs = make_specs([sc], ["eospp"], 0, 2, Budget(generations=1))
    return specs, Sweep(tmp_path / "sweep", specs)


#: A finished run's JSON edited by hand: a field the tables read of the wrong type or range.
EDITED_FIELDS = {"steps-abc": {"steps": "abc"}, "steps-negative": {"steps": -1},
                 "steps-float": {"steps": 2.5}, "min-separation-list": {"min_separation": [1]},
                 "path-length-nan": {"path_length": math.nan},
                 "clearance-string": {"min_clearance": "1"}, "success-yes": {"success": "yes"},
                 "outcome-unknown": {"outcome": "landed"}, "another-run": {"run": 7},
                 "success-not-outcome": {"success": True, "outcome": "timeout"}}


@pytest.mark.parametrize("damage", ["json-list", "json-missing-keys", "npz-deleted",
                                    "npz-garbage", *EDITED_FIELDS])
def test_resume_redoes_a_run_whose_files_cannot_be_trusted(tmp_path: Path,
                                                           damage: str) -> None:
    from eospp.experiments.runner import run_sweep

    specs, sweep = _tiny_sweep(tmp_path)
    with ThreadPoolExecutor(1) as ex:
        run_sweep(specs, sweep.out, ex)
    victim = specs[0]
    before = json.loads(sweep.json_path(victim).read_text())
    if damage == "json-list":
        sweep.json_path(victim).write_text("[]")
    elif damage == "json-missing-keys":
        sweep.json_path(victim).write_text('{"error": null}')
    elif damage in EDITED_FIELDS:
        assert before["error"] is None  # a finished run
        sweep.json_path(victim).write_text(json.dumps({**before, **EDITED_FIELDS[damage]}))
    elif damage == "npz-deleted":
        sweep.npz_path(victim).unlink()
    else:
        sweep.npz_path(victim).write_bytes(b"not a zip")
    with ThreadPoolExecutor(1) as ex:
        records = run_sweep(specs, sweep.out, ex, resume=True)
    assert len(records) == 2
    again = json.loads(sweep.json_path(victim).read_text())
    measured = ("wall_time_s", "plan_time_ms_p50", "plan_time_ms_p99", "plan_time_ms_max")
    assert ({k: v for k, v in again.items() if k not in measured}
            == {k: v for k, v in before.items() if k not in measured})
    assert again["pid"] == os.getpid()
    load_trajectory(sweep.npz_path(victim))


# ------------------------------------------------------------- presets through the API


def test_the_api_honours_the_preset_and_refuses_an_unknown_one() -> None:
    positions = _grid(9)
    obs = _observation(positions, positions + 2.0)
    settings = PlannerSettings(preset="fast")
    budget = Budget(generations=2)
    plan = eospp.plan(positions, positions + 2.0, bounds=obs.bounds, budget=budget,
                      settings=settings, seed=3)
    direct = FastPlanner(settings, budget, np.random.default_rng(3)).plan(obs)
    np.testing.assert_array_equal(plan.levels, direct.levels)
    np.testing.assert_array_equal(plan.headings, direct.headings)
    with pytest.raises(ValueError, match=r"PlannerSettings\.preset"):
        PlannerSettings(preset="bogus")


# ------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(("call", "field"), [
    (lambda: eospp.plan([[1, 1]], [[2, 2]], obstacles=None), "obstacles"),
    (lambda: Budget(seconds="0.02"), "Budget.seconds"),
    (lambda: eospp.plan([[1, 1]], [[2, 2]], seed="x"), "seed"),
    (lambda: eospp.plan([[1, 1]], [[2, 2]], obstacles=[Obstacle((1.0, 2.0, 3.0), 1.0)]),
     r"obstacles\[0\].center"),
    (lambda: Budget(generations=2.5), "Budget.generations"),
    (lambda: Budget(seconds=-1.0), "Budget.seconds"),
    (lambda: Budget(generations=-1), "Budget.generations"),
    (lambda: Budget(evaluations=-5), "Budget.evaluations"),
    (lambda: eospp.plan([[1 + 1j, 1]], [[2, 2]]), "positions"),
])
def test_a_bad_argument_is_a_value_error_naming_it(call, field: str) -> None:
    with pytest.raises(ValueError, match=f"^{field}"):
        call()


# ------------------------------------------------------------- output files


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_take_their_mode_from_the_umask(tmp_path: Path, umask: int,
                                                      mode: int) -> None:
    old = os.umask(umask)
    try:
        atomic_write_bytes(tmp_path / "f.json", b"{}")
    finally:
        os.umask(old)
    assert (tmp_path / "f.json").stat().st_mode & 0o777 == mode


def test_run_help_says_that_out_overwrites_its_files(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    assert "overwritten" in " ".join(capsys.readouterr().out.split())


# ------------------------------------------------------------- the terminal


def test_control_characters_from_a_scenario_are_escaped_on_the_terminal(tmp_path: Path,
                                                                        capsys) -> None:
    assert terminal_safe("a\x1b[31m\x07\r\u202eb · é") == "a\\x1b[31m\\x07\\r\\u202eb · é"
    path = tmp_path / "evil.toml"
    path.write_text('name = "evil\\u001b[2J\\u0007\\r\\u202e"\n[run]\nmax_steps = 2\n')
    assert cli.main(["run", str(path), "--generations", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("evil\\x1b[2J\\x07\\r\\u202e · eospp")
    assert not any(ch in out for ch in "\x1b\x07\r\u202e")


# ------------------------------------------------------------- wind towards a wall

WALL_WIND = """
name = "wall-wind"
[swarm]
start  = { kind = "grid", rows = 3, cols = 3, spacing = 2.0, center = [30.0, 50.0] }
target = { kind = "grid", rows = 3, cols = 3, spacing = 2.0, center = [30.0, 57.0] }
[wind]
velocity = [0.0, 1.9]
[run]
max_steps = 60
[planner]
preset = "paper"   # its one-step ES lets the wind carry UAVs over the wall (the guided
                   # default predicts the drift and mostly holds them inside)
"""


def test_uavs_blown_out_of_the_workspace_are_counted(tmp_path: Path, capsys) -> None:
    from eospp.experiments.runner import CSV_COLUMNS
    from eospp.results.metrics import compute_metrics
    from eospp.world.loop import run

    result = run(parse_scenario(WALL_WIND), seed=0, budget=Budget(generations=2))
    outside = ((result.positions[1:, :, 1] > 60.0).any(axis=1)).sum()
    assert outside > 0
    assert compute_metrics(result).workspace_violations == outside
    assert "workspace_violations" in CSV_COLUMNS
    path = tmp_path / "wall.toml"
    path.write_text(WALL_WIND)
    assert cli.main(["run", str(path), "--generations", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["workspace_violations"] == outside


# ------------------------------------------------------------- pipes and full disks


def _shell(command: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", command], capture_output=True, text=True, env=ENV,
                          timeout=120)


def test_a_closed_pipe_is_quiet_and_a_full_disk_is_exit_1() -> None:
    eospp_cmd = f"{sys.executable} -m eospp"
    done = _shell(f"{eospp_cmd} run --scenario calm --generations 1 --json | true; "
                  "echo ${PIPESTATUS[0]}")
    assert done.stdout.strip() == "0" and done.stderr == ""
    done = _shell(f"{eospp_cmd} scenarios | head -1; echo ${{PIPESTATUS[0]}}")
    assert done.stdout.splitlines()[-1] == "0" and done.stderr == ""
    if not Path("/dev/full").exists():
        return
    for command in ("scenarios", "run --scenario calm --generations 1 --json"):
        done = _shell(f"{eospp_cmd} {command} > /dev/full")
        assert done.returncode == 1, done.stderr
        assert done.stderr.startswith("eospp: error: cannot write standard output")
        assert done.stderr.count("\n") == 1


# ======================================================================================
# Hostile inputs on the new surfaces (docs/robustness.md, "Hostile inputs on the new
# surfaces"): the show export and its safety report, --out, the replay. File-system cases
# are real subprocesses of the CLI.

CROSSING = """
name = "crossing-2"
description = "Two UAVs cross diagonally in one 1.5 s step: 6 m apart at both ends, 0 m halfway."
[swarm]
start  = { kind = "points", points = [[27.0, 27.0], [27.0, 33.0]] }
target = { kind = "points", points = [[33.0, 33.0], [33.0, 27.0]] }
assignment = "fixed"
[limits]
tau = 1.5
speed_levels = [0.0, 6.0]
[run]
max_steps = 20
"""

SMALL = """
name = "{name}"
[swarm]
start  = {{ kind = "grid", rows = {rows}, cols = {rows}, spacing = 4.0, center = [20.0, 20.0] }}
target = {{ kind = "grid", rows = {rows}, cols = {rows}, spacing = 4.0, center = [40.0, 20.0] }}
[plant]
altitude = {altitude}
[run]
max_steps = 2
"""


def _small(tmp_path: Path, rows: int = 2, altitude: float = 10.0, name: str = "small") -> Path:
    path = tmp_path / f"small-{rows}.toml"
    path.write_text(SMALL.format(rows=rows, altitude=altitude, name=name))
    return path


def _eospp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*EOSPP, *args], capture_output=True, text=True, env=ENV,
                          timeout=300)


def _one_line_error(done: subprocess.CompletedProcess, *words: str) -> None:
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.startswith("eospp: error: ") and done.stderr.count("\n") == 1, \
        done.stderr
    assert "Traceback" not in done.stderr
    for word in words:
        assert word in done.stderr, done.stderr


def test_a_crossing_between_samples_fails_the_show_safety_report(tmp_path: Path) -> None:
    from eospp.results.export import read_skyc, sample_show

    scenario, out = tmp_path / "crossing.toml", tmp_path / "out"
    scenario.write_text(CROSSING)
    done = _eospp("run", str(scenario), "--planner", "capt", "--out", str(out),
                  "--export", "csv,skyc")
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads((out / "safety.json").read_text())
    assert report["run"]["outcome"] == "collision"
    assert report["series"]["min_distance"] == pytest.approx([6.0, 6.0])  # both samples pass
    check = report["checks"]["min_distance"]
    assert check["value"] == pytest.approx(0.0, abs=1e-9) and not check["ok"]
    assert check["t"] == pytest.approx(0.75) and check["uavs"] == [0, 1]
    assert check["step"] == 0 and check["violations"] == 1
    assert report["ok"] is False
    assert report["failures"][0].startswith("the simulator recorded a collision: two UAVs")
    page = (out / "safety.md").read_text()
    assert "Verdict: **FAIL**" in page and "recorded a collision" in page
    # the show file flies the same straight lines: sampled densely, the same closest approach
    t = np.linspace(0.0, 1.5, 3001)
    xyz = sample_show(read_skyc(out / "show.skyc"), t)
    assert np.linalg.norm(xyz[:, 0] - xyz[:, 1], axis=1).min() == pytest.approx(0.0, abs=1e-3)


def test_a_run_recorded_with_a_collision_or_a_violation_never_passes(tmp_path: Path) -> None:
    from eospp.results.export import ShowLimits, show_safety
    from eospp.world.record import Outcome

    result = eospp.run(parse_scenario(CROSSING), "capt", seed=0)
    assert result.outcome == Outcome.COLLISION
    # positions a show would pass: two parallel lanes 13 m apart at 4 m/s
    lanes = np.array([[[27.0, 27.0], [27.0, 40.0]], [[33.0, 27.0], [33.0, 40.0]]])
    apart = dataclasses.replace(result, positions=lanes)
    loose = ShowLimits(min_distance=0.1)
    collided = show_safety(apart, loose)
    assert collided["checks"]["min_distance"]["ok"] and not collided["ok"]
    assert collided["failures"][0].startswith("the simulator recorded a collision")
    violated = show_safety(dataclasses.replace(apart, outcome=Outcome.SUCCESS, collision=""),
                           loose)
    assert not violated["ok"] and violated["run"]["safety_violations"] == 1
    assert "safety violations, the first at step 0" in violated["failures"][0]
    clean = dataclasses.replace(apart, outcome=Outcome.SUCCESS, collision="",
                                min_separation=np.array([13.0]))
    assert show_safety(clean, loose)["ok"]  # the control: a clean run can pass
    assert show_safety(clean, loose)["failures"] == []


@pytest.mark.parametrize("command", ["run", "reproduce", "compare"])
def test_nothing_is_written_through_a_symlinked_subfolder_of_out(tmp_path: Path,
                                                                 command: str) -> None:
    elsewhere, out = tmp_path / "elsewhere", tmp_path / "out"
    elsewhere.mkdir()
    out.mkdir()
    (elsewhere / "drone_000.csv").write_text("the user's own\n")
    folder = "csv" if command == "run" else "runs"
    (out / folder).symlink_to(elsewhere, target_is_directory=True)
    sweep = ["--runs", "1", "--generations", "1", "--out", str(out)]
    args = {"run": ["run", str(_small(tmp_path)), "--generations", "1", "--out", str(out),
                    "--export", "csv"],
            "reproduce": ["reproduce", *sweep],
            "compare": ["compare", "--planners", "eospp", "--scenarios", "calm", *sweep]}
    done = _eospp(*args[command])
    _one_line_error(done, "--out", f"{out / folder} is a symbolic link")
    assert done.stdout == ""  # refused before flying
    assert [p.name for p in elsewhere.iterdir()] == ["drone_000.csv"]
    assert (elsewhere / "drone_000.csv").read_text() == "the user's own\n"
    assert sorted(p.name for p in out.iterdir()) == [folder]


def test_a_symlinked_drone_file_is_replaced_not_followed(tmp_path: Path) -> None:
    """The file symlinks' rule the folder rule above is consistent with."""
    mine, out = tmp_path / "mine.csv", tmp_path / "out"
    mine.write_text("the user's own\n")
    (out / "csv").mkdir(parents=True)
    (out / "csv" / "drone_000.csv").symlink_to(mine)
    done = _eospp("run", str(_small(tmp_path)), "--generations", "1", "--out", str(out),
                  "--export", "csv")
    assert done.returncode == 0, done.stderr[-2000:]
    assert mine.read_text() == "the user's own\n"
    written = out / "csv" / "drone_000.csv"
    assert not written.is_symlink() and written.read_text().startswith("t,x,y,z,red,green,blue\n")


def test_a_smaller_export_over_a_larger_one_leaves_only_its_own_drone_files(
        tmp_path: Path) -> None:
    from eospp.results.export import read_csv_dir

    out = tmp_path / "out"
    done = _eospp("run", str(_small(tmp_path, rows=3)), "--generations", "1", "--out",
                  str(out), "--export", "csv")
    assert done.returncode == 0, done.stderr[-2000:]
    assert len(list((out / "csv").glob("drone_*.csv"))) == 9
    (out / "csv" / "notes.txt").write_text("kept\n")  # not the export's: left alone
    (out / "csv" / "drone_0042.csv").write_text("kept\n")  # not a name the export writes
    done = _eospp("run", str(_small(tmp_path, rows=2)), "--generations", "1", "--out",
                  str(out), "--export", "csv")
    assert done.returncode == 0, done.stderr[-2000:]
    names = sorted(p.name for p in (out / "csv").iterdir())
    assert names == ["drone_000.csv", "drone_001.csv", "drone_002.csv", "drone_003.csv",
                     "drone_0042.csv", "notes.txt"]
    back = read_csv_dir(out / "csv")
    assert back.positions.shape[1] == 4
    assert json.loads((out / "safety.json").read_text())["uavs"] == 4


@pytest.mark.parametrize("where", ["read-only filesystem", "permission bits",
                                   "under a regular file"])
@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_an_out_that_cannot_be_written_is_refused_before_flying(tmp_path: Path, where: str,
                                                                command: str) -> None:
    if where == "read-only filesystem":
        out = Path("/sys")  # sysfs: no file can be created there, not even by root
        if not out.is_dir():
            pytest.skip("no /sys to try")
        try:
            fd, probe = tempfile.mkstemp(dir=out)
        except OSError:
            pass
        else:
            os.close(fd)
            os.unlink(probe)
            pytest.skip("/sys takes new files on this machine")
        why = "cannot write into"
    elif where == "permission bits":
        if os.geteuid() == 0:
            pytest.skip("root writes whatever the permission bits (the /sys case covers root)")
        out = tmp_path / "locked"
        out.mkdir(mode=0o500)
        why = "cannot write into"
    else:
        (tmp_path / "file").write_text("")
        out = tmp_path / "file" / "out"
        why = "cannot create"
    args = (["run", str(_small(tmp_path)), "--generations", "1", "--export", "csv,skyc"]
            if command == "run" else ["reproduce", "--runs", "1", "--generations", "1"])
    done = _eospp(*args, "--out", str(out))
    _one_line_error(done, f"--out: {why} {out}")
    assert ".tmp" not in done.stderr and done.stdout == ""


def test_a_scenario_name_is_text_in_the_safety_report(tmp_path: Path) -> None:
    out = tmp_path / "out"
    hostile = 'x\\n<script>alert(1)</script>\\n| a | b |\\n# h *e* [l](http://x)'
    done = _eospp("run", str(_small(tmp_path, name=hostile)), "--generations", "1",
                  "--out", str(out), "--export", "skyc")
    assert done.returncode == 0, done.stderr[-2000:]
    page = (out / "safety.md").read_text()
    lines = page.splitlines()
    assert "<script" not in page and "&lt;script&gt;" in lines[0]
    assert lines[0].startswith("# Show safety report: x\\\\n&lt;script&gt;")  # renders as x\n<
    assert next(line for line in lines if line.startswith("|")) == \
        "| check | limit | worst | at t (s) | UAV | verdict |"
    assert sum(line.startswith("|") for line in lines) == 6  # the report's own table
    assert sum(line.startswith("#") for line in lines) == 1
    assert "\\| a \\| b \\|" in lines[0] and "\\*e\\*" in lines[0] and "\\[l\\]" in lines[0]


def test_the_export_flies_a_2d_run_at_its_plant_altitude(tmp_path: Path) -> None:
    from eospp.results.export import read_csv_dir, read_skyc, sample_show

    out = tmp_path / "out"
    done = _eospp("run", str(_small(tmp_path, altitude=50.0)), "--generations", "1", "--out",
                  str(out), "--export", "csv,skyc")
    assert done.returncode == 0, done.stderr[-2000:]
    assert np.all(read_csv_dir(out / "csv").positions[..., 2] == 50.0)
    spec = read_skyc(out / "show.skyc")
    assert np.all(sample_show(spec, np.array([0.0, 0.2, 0.4]))[..., 2] == 50.0)
    assert load_trajectory(out / "trajectory.npz")["altitude"] == 50.0
# =================================================== hostile inputs on the new surfaces:
# dynamics, limits and the library API (docs/robustness.md, "Dynamics, limits and the
# library API")

ACCEL_WIND = builtin_text("accel-wind")
CALM_3D = builtin_text("3d-calm")


def _scenario_file(tmp_path: Path, text: str, old: str, new: str) -> Path:
    assert old in text
    path = tmp_path / "hostile.toml"
    path.write_text(text.replace(old, new))
    return path


def test_an_acceleration_that_cannot_stop_ends_at_once_with_one_line(tmp_path: Path
                                                                     ) -> None:
    """1e-100 m/s² was accepted and `eospp run` never ended (a loop of speed / (a τ)
    steps per evaluation); a real process, so a hang fails the test instead of holding it."""
    path = _scenario_file(tmp_path, ACCEL_WIND, "max_acceleration = 1.5",
                          "max_acceleration = 1e-100")
    done = subprocess.run([*EOSPP, "run", str(path), "--generations", "1"],
                          capture_output=True, text=True, env=ENV, timeout=60)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.startswith("eospp: error: dynamics.max_acceleration: braking from the "
                                  "top speed 2 m/s at 1e-100 m/s² takes 1e+101 steps")
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr


@pytest.mark.parametrize(("old", "new", "message"), [
    ("max_acceleration = 1.5", "max_acceleration = 1e-300", "dynamics.max_acceleration: "),
    ("max_acceleration = 1.5", "max_acceleration = 1e-160", "dynamics.max_acceleration: "),
    ("max_acceleration = 1.5", "max_acceleration = 0.00099", "dynamics.max_acceleration: "
     "braking from the top speed 2 m/s at 0.00099 m/s² takes 1.01e+04 steps of 0.2 s, and "
     "at most 10000 are allowed"),
    ("d_uav = 1.5", "d_uav = 1e-300", "limits.d_uav: must be at least 0.001 m"),
    ("[dynamics]\nmax_acceleration = 1.5\nmax_turn_rate = 90.0",
     "[plant]\nmax_acceleration = 1e-100", "plant.max_acceleration: braking from the top "),
], ids=["1e-300", "1e-160", "just-below-the-floor", "d_uav-1e-300", "plant"])
def test_limits_that_cannot_be_flown_are_one_line_and_exit_2(tmp_path: Path, capsys,
                                                             old: str, new: str,
                                                             message: str) -> None:
    """These raised OverflowError in `packing_pairs` (a traceback) or never ended."""
    path = _scenario_file(tmp_path, ACCEL_WIND, old, new)
    assert cli.main(["run", str(path), "--generations", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"eospp: error: {message}"), err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_the_smallest_acceleration_allowed_loads_and_the_library_refuses_less() -> None:
    floor = ACCEL_WIND.replace("max_acceleration = 1.5", "max_acceleration = 0.001")
    assert parse_scenario(floor).limits.dynamics.max_acceleration == 0.001
    too_small = Limits(dynamics=Dynamics(1e-100))
    with pytest.raises(ValueError, match=r"^dynamics\.max_acceleration: braking from"):
        eospp.plan([[1.0, 1.0]], [[5.0, 5.0]], limits=too_small,
                   budget=Budget(generations=1))


def test_packing_pairs_is_at_most_every_pair_for_any_separation() -> None:
    assert packing_pairs(9, 1e9, 1e-300) == 36  # ((2 r + d) / d)² overflowed
    assert packing_pairs(9, 1e9, 1e-300, dimension=3) == 36
    assert packing_pairs(100, 3.0, 1.5) == 100 * (int(5.0**2) - 1) // 2  # as it was


def test_a_second_sigterm_after_the_record_is_written_keeps_exit_status_143(
        tmp_path: Path, signalled_at_step) -> None:
    # Sent once the run's last file (replay.html) is written, it lands as the command
    # returns or while the interpreter exits: the handler restored SIGTERM's default action
    # there, and the process ended by the signal (-15; the 0.2 s of `twice` below can reach
    # that far on a fast machine).
    out = tmp_path / "out"
    code, stderr = _terminated_after(
        signalled_at_step, [*EOSPP, "run", "--scenario", "obstacle", "--budget-ms", "100",
                            "--out", str(out)], 3, tmp_path, again_when=out / "replay.html")
    assert code == 143, stderr[-2000:]
    assert (out / "metrics.json").is_file()


def test_sigterm_twice_during_a_long_braking_flight_in_wind_ends_it(tmp_path: Path,
                                                                    signalled_at_step) -> None:
    """The smallest acceleration allowed (a stop from 2 m/s takes 10,000 steps), with wind:
    a SIGTERM writes the record (its metrics' lower bound in closed form), and a second
    one during that clean-up does not keep it from ending."""
    path = _scenario_file(tmp_path, ACCEL_WIND, "max_acceleration = 1.5",
                          "max_acceleration = 0.001")
    out = tmp_path / "out"
    code, stderr = _terminated_after(
        signalled_at_step, [*EOSPP, "run", str(path), "--budget-ms", "50", "--out", str(out)],
        3, tmp_path, twice=True)
    assert code == 143, stderr[-2000:]
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["lower_bound_steps"] > 0
    assert metrics["steps"] >= 3


def test_a_vertical_speed_that_cannot_climb_is_one_line_and_exit_2(tmp_path: Path,
                                                                   capsys) -> None:
    """1e-300 m/s with targets at other heights: `ValueError: cost matrix is infeasible`
    (a traceback from the assignment's travel times)."""
    path = _scenario_file(tmp_path, CALM_3D, "max_vertical_speed = 1.0",
                          "max_vertical_speed = 1e-300")
    assert cli.main(["run", str(path), "--generations", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("eospp: error: limits.max_vertical_speed: times tau must exceed "
                          "1e-09 m (a UAV must be able to climb), got 2e-301"), err
    assert err.count("\n") == 1


def _changed(**changes) -> eospp.Scenario:
    sc = builtin_scenario("calm")
    parts = {"run": sc.run, "limits": sc.limits}
    for key in list(changes):
        if key in ("collision_distance", "max_steps"):
            parts["run"] = dataclasses.replace(parts["run"], **{key: changes.pop(key)})
        elif key == "d_obs":
            parts["limits"] = dataclasses.replace(parts["limits"], d_obs=changes.pop(key))
    return dataclasses.replace(sc, **parts, **changes)


@pytest.mark.parametrize(("changes", "message"), [
    ({"collision_distance": 0.0}, "run.collision_distance: must be > 0, got 0"),
    ({"collision_distance": -1.0}, "run.collision_distance: must be > 0, got -1"),
    ({"classes": (UAVClass(count=4, radius=0.75, speed_levels=(0.0, 2.0)),)},
     "swarm.classes: the counts sum to 4 but swarm.start has 9 points"),
    ({"wind": Wind(velocity=(0.5, 0.0, 0.2))},
     "wind.velocity: must be an array of two numbers [x, y]"),
    ({"d_obs": math.nan}, "limits.d_obs: must be finite, got nan"),
    ({"max_steps": 2.5}, "run.max_steps: must be an integer, got a number"),
], ids=["collision-0", "collision-minus-1", "classes", "wind-xyz", "d_obs-nan", "steps"])
def test_a_scenario_changed_in_code_is_checked_before_it_flies(changes, message) -> None:
    """`dataclasses.replace` bypassed the reader: collision_distance 0 or -1 passed a
    0.000 m approach as success, the class counts raised IndexError, an (x, y, z) wind a
    broadcast error. `Scenario.validate` applies the reader's rules; `run` and `simulate`
    call it."""
    sc = _changed(**changes)
    for check in (sc.validate,
                  lambda: eospp.run(sc, "eospp", budget=Budget(generations=1)),
                  lambda: eospp.simulate(dataclasses.replace(
                      builtin_scenario("calm").instantiate(np.random.default_rng(0)),
                      scenario=sc), EOSPPPlanner(PlannerSettings(), Budget(generations=1),
                                                 np.random.default_rng(0)))):
        with pytest.raises(ValueError) as info:
            check()
        assert str(info.value).startswith(message), str(info.value)


def test_a_scenario_unpickled_in_a_fresh_process_validates() -> None:
    """A sweep's worker holds a Scenario it unpickled, and a lazy `eospp.scenario` may not
    have imported the reader: `validate` imports it itself."""
    import pickle

    script = ("import pickle, sys\n"
              "scenario = pickle.loads(sys.stdin.buffer.read())\n"
              "scenario.validate()\n"
              "bad = __import__('dataclasses').replace(scenario, name=3)\n"
              "try:\n"
              "    bad.validate()\n"
              "except ValueError as exc:\n"
              "    print(exc)\n")
    done = subprocess.run([sys.executable, "-c", script],
                          input=pickle.dumps(builtin_scenario("calm")), capture_output=True,
                          env=ENV, timeout=120)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    assert done.stdout.decode() == "name: must be a string, got an integer\n"


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_scenario_validates(name: str) -> None:
    builtin_scenario(name).validate()  # the tables of a scenario read back by the reader


@pytest.mark.parametrize(("level", "heading", "message"), [
    (1.7, 0.3, "action level: must be integers, got floats (1.7"),
    (-0.9, 0.3, "action level: must be integers, got floats (-0.9"),
    ("2", 0.3, "action level: must be integers, got strings ('2'"),
    (1, 0.3 + 1.0j, "action heading: must be real numbers (rad), got complex numbers"),
], ids=["1.7", "-0.9", "string", "complex"])
def test_both_environments_refuse_the_same_bad_actions(level, heading, message) -> None:
    """`parallel_env` truncated 1.7 to 1, −0.9 to 0 and "2" to 2, and `SwarmEnv` dropped a
    complex heading's imaginary part: one check of an action for both."""
    pytest.importorskip("pettingzoo")
    from eospp.env.parallel import SwarmParallelEnv
    from eospp.env.swarm import SwarmEnv

    swarm, parallel = SwarmEnv("calm"), SwarmParallelEnv("calm")
    swarm.reset(seed=0)
    parallel.reset(seed=0)
    with pytest.raises(ValueError) as gym_error:
        swarm.step({"level": np.full(9, level), "heading": np.full(9, heading)})
    with pytest.raises(ValueError) as pz_error:
        parallel.step({a: {"level": level, "heading": np.array([heading])}
                       for a in parallel.agents})
    assert str(gym_error.value).startswith(message)
    assert str(pz_error.value).startswith(message)
    assert parallel.core.world.step_index == swarm.core.world.step_index == 0


def test_the_parallel_env_refuses_a_heading_of_three_numbers() -> None:
    pytest.importorskip("pettingzoo")
    from eospp.env.parallel import SwarmParallelEnv

    env = SwarmParallelEnv("calm")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions\['uav_0'\]\['heading'\]: must be one "
                                         r"number or a \(1,\) array, got shape \(3,\)"):
        env.step({a: {"level": 1, "heading": np.array([0.1, 0.2, 0.3])} for a in env.agents})


@pytest.mark.parametrize(("damage", "message"), [
    ("nan", "positions holds NaN or inf"),
    ("tau", "tau must be finite and > 0, got -0.2"),
    ("assignment", "assignment must index the 9 target points (or be -1), got 50..58"),
], ids=["nan", "tau", "assignment"])
def test_animate_refuses_a_crafted_trajectory_in_one_line(tmp_path: Path, capsys,
                                                          damage: str, message: str) -> None:
    from eospp.results.storage import save_trajectory

    sc = builtin_scenario("calm")
    result = eospp.run(dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3)),
                       budget=Budget(generations=1))
    positions = result.positions.copy()
    positions[1, 2, 0] = np.nan
    crafted = {"nan": {"positions": positions}, "tau": {"tau": -0.2},
               "assignment": {"assignment": result.assignment + 50}}[damage]
    save_trajectory(dataclasses.replace(result, **crafted), tmp_path / "trajectory.npz")
    assert cli.main(["animate", str(tmp_path), "--formats", "gif"]) == 2
    err = capsys.readouterr().err
    npz = tmp_path / "trajectory.npz"
    assert err == f"eospp: error: {npz}: not a trajectory file ({message})\n"
    assert not (tmp_path / "animation.gif").exists()


def test_plan_refuses_a_nan_obstacle_clearance_without_obstacles() -> None:
    with pytest.raises(ValueError, match=r"^limits\.d_obs: must be a finite number > 0, "
                                         r"got nan"):
        eospp.plan([[1.0, 1.0]], [[5.0, 5.0]], limits=Limits(d_obs=math.nan),
                   budget=Budget(generations=1))


def test_a_2d_planner_given_a_3d_observation_names_the_dimension() -> None:
    pytest.importorskip("pyrvo")
    from eospp.planners.orca import ORCAPlanner

    positions = np.array([[10.0, 10.0, 10.0], [20.0, 20.0, 10.0]])
    observation = Observation(step=0, positions=positions, targets=positions + 5.0,
                              obstacle_centers=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
                              obstacle_velocities=np.zeros((0, 3)),
                              obstacle_clearance=np.zeros(0), limits=Limits(),
                              bounds=[[0.0, 60.0], [0.0, 60.0], [0.0, 30.0]])
    with pytest.raises(ValueError, match=r"^observation: planner 'orca' plans in 2D only, "
                                         r"got a 3D observation"):
        ORCAPlanner(np.random.default_rng(0)).plan(observation)


def test_the_baseline_refuses_speed_levels_changed_after_its_one_plan() -> None:
    """It held level indices into the first step's levels: fewer levels later raised
    IndexError."""
    from eospp.planners.baseline import BaselinePlanner

    planner = BaselinePlanner(PlannerSettings(preset="paper"), Budget(generations=1),
                              np.random.default_rng(0))
    first = _observation(_grid(4), bounds=[[0.0, 60.0], [0.0, 60.0]])
    held = planner.plan(first)
    assert planner.plan(first).levels.tolist() == held.levels.tolist()
    fewer = dataclasses.replace(first, limits=Limits(speed_levels=(0.0, 1.0)))
    with pytest.raises(ValueError, match=r"^limits\.speed_levels: the baseline holds the "
                                         r"levels planned at its first step"):
        planner.plan(fewer)


def test_give_way_out_of_time_ends_when_the_uavs_in_conflict_already_hover() -> None:
    """Under `[dynamics]` hover brakes and still moves: a UAV flying at 2 m/s at 0.05 m/s²
    stays in its conflict while hovering, and the cheap layer's out-of-time loop (every UAV
    in a conflict set to hover, until none is) never ended (`eospp run` of accel-wind at
    0.05 m/s² and --budget-ms 5 stalled in a step after about 150). An alarm, so a hang
    fails the test instead of holding it."""
    from eospp.planners.fallback import give_way

    def hung(*_: object) -> None:
        raise TimeoutError("give_way did not return")

    problem = StepProblem.build(
        np.array([[10.0, 10.0], [11.8, 10.0]]), np.array([[30.0, 10.0], [11.8, 30.0]]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]),
        velocities=np.array([[2.0, 0.0], [0.0, 0.0]]), dynamics=Dynamics(0.05))
    passed = Deadline(time.perf_counter, 0.0)
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(30)
    try:
        levels, headings = give_way(problem, np.array([2, 2]), np.array([0.0, math.pi / 2]),
                                    np.array([20.0, 20.0]), passed)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert levels.tolist() == [0, 0]  # both hover: all the cheap layer can do
    assert not problem.evaluate(levels[None, :], headings[None, :]).feasible[0]  # judged there
