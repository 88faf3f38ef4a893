"""cosim design: the study (Optuna on SQLite) resumes without repeating, a killed run loses only
the trial it was in, every Pareto point's scenario reproduces its walk, bad design entries are
one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "design_dc.yaml"


def cosim(*args, **kw):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True, text=True, cwd=ROOT, **kw)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("design") / "study"
    first = cosim("design", SMALL, "--out", out, "--trials", 3, "--workers", 1, "--quiet")
    resumed = cosim("design", SMALL, "--out", out, "--trials", 3, "--workers", 1, "--quiet", "--resume")
    return out, first, resumed


def test_resume_continues_the_study_and_repeats_nothing(study):
    import optuna

    out, first, resumed = study
    assert first.returncode in (0, 3) and resumed.returncode in (0, 3), first.stderr + resumed.stderr
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials.number) == list(range(6)) and set(trials.state) == {"complete"}
    keys = ["gait.cycle_time", "control.xed", "control.xsd", "gait.step_length"]
    assert not trials.duplicated(subset=keys).any()  # the resumed sampler did not start over
    loaded = optuna.load_study(study_name="design_dc-design", storage=f"sqlite:///{out / 'study.db'}")
    assert len(loaded.trials) == 6
    # a walk's slide and turn reach the sampler's grade (Outcome.shortfall), within the verdict's limits
    from cosim.model.verdict import SLIP_LIMIT, TILT_LIMIT

    walks = [t.user_attrs for t in loaded.trials if t.user_attrs["stage"] == "feasible"]
    assert walks or first.returncode == 3
    assert all(0 <= w["slip_m"] <= SLIP_LIMIT and 0 <= w["tilt_rad"] <= TILT_LIMIT for w in walks), walks
    sidecar = {f["name"]: f for f in json.loads((out / "trials.columns.json").read_text())["schema"]["fields"]}
    assert sidecar["gait.cycle_time"]["unit"] == "s" and sidecar["speed_m_s"]["unit"] == "m/s"
    assert sidecar["control.xed"]["unit"] == "1" and "fraction of gait.step_length" in sidecar["control.xed"]["description"]


def test_each_pareto_point_s_scenario_reproduces_its_walk(study, tmp_path):
    out, _, resumed = study
    pareto = pd.read_csv(out / "pareto.csv")
    if pareto.empty:
        assert resumed.returncode == 3 and resumed.stdout.startswith("NO WALK")
        pytest.skip("no trial of this budget walks (the study's verdict); nothing to reproduce")
    assert resumed.returncode == 0 and resumed.stdout.startswith("fastest walk: ")
    assert (pareto.stage == "feasible").all() and (out / "pareto.png").is_file()
    row = pareto.iloc[0]
    best = out / "best" / f"trial_{int(row['number'])}.yaml"
    sim = cosim("simulate", best, "--set", "plant.gif=false", "--out", tmp_path / "sim")
    assert sim.returncode == 0, sim.stdout + sim.stderr
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())["simulation"]
    assert summary["stable"] and summary["margin_m"] == pytest.approx(row["margin_m"], abs=1e-9)


def test_a_killed_run_loses_only_the_trial_it_was_in(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "design", str(SMALL), "--out", str(out), "--trials", "6",
                             "--workers", "1", "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    import sqlite3

    deadline = time.time() + 300
    states = []
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
        # read-only, straight from SQLite: opening the study through Optuna would create its tables
        # beside the run that is creating them
        try:
            with sqlite3.connect(f"file:{out / 'study.db'}?mode=ro", uri=True) as db:
                states = [row[0] for row in db.execute("SELECT state FROM trials ORDER BY number")]
        except sqlite3.Error:  # not made yet
            continue
        if "COMPLETE" in states and states[-1] == "RUNNING":
            break
    assert proc.poll() is None, f"the study ended before it could be killed mid-trial: {proc.communicate()[1][-500:]}"
    os.killpg(proc.pid, signal.SIGKILL)  # the parent, its worker and the trial's child at once
    proc.wait(timeout=30)
    done = states.count("COMPLETE")
    time.sleep(7)  # past the heartbeat's grace period (3 x 2 s): the killed trial is stale
    resumed = cosim("design", SMALL, "--out", out, "--trials", 1, "--workers", 1, "--quiet", "--resume")
    assert resumed.returncode in (0, 3), resumed.stderr
    states = pd.read_csv(out / "trials.csv").state.tolist()
    assert states[:done] == ["complete"] * done          # nothing finished was lost
    assert states[done] == "fail" and states.count("fail") == 1  # only the trial it was in
    assert states[-1] == "complete" and len(states) == done + 2


def test_a_trial_killed_before_its_first_heartbeat_is_failed_on_resume(tmp_path, monkeypatch):
    # Optuna's stale check passes over a running trial with no heartbeat; the resume's own check
    # fails it once it is older than the grace period, and leaves it running before
    import optuna

    from cosim.filter import design

    study = optuna.create_study(storage=design._storage(tmp_path), directions=["maximize"])
    first = study.ask()  # no heartbeat: ask() does not start the heartbeat thread
    second = study.ask()
    monkeypatch.setattr(design, "HEARTBEAT", 10.0)  # both younger than its 30 s grace
    design._fail_unbeaten(study, tmp_path)
    states = {t.number: t.state for t in study.get_trials()}
    assert states[first.number] == optuna.trial.TrialState.RUNNING and states[second.number] == optuna.trial.TrialState.RUNNING
    monkeypatch.setattr(design, "HEARTBEAT", 0.01)  # both now older than its grace period
    time.sleep(0.1)
    design._fail_unbeaten(study, tmp_path)
    states = {t.number: t.state for t in study.get_trials()}
    assert states[first.number] == optuna.trial.TrialState.FAIL and states[second.number] == optuna.trial.TrialState.FAIL


@pytest.mark.parametrize("entry, message", [
    ("{low: 5, high: 3}", "design.space.gait.cycle_time: low 5 must be below high 3"),
    ("{low: 0, high: 3, log: true}", "design.space.gait.cycle_time: a log range needs low > 0 (got 0)"),
    ("{low: 2}", "design.space.gait.cycle_time: a range needs low and high (or give choices)"),
])
def test_a_bad_design_entry_is_one_line(tmp_path, entry, message):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(SMALL.read_text().replace("    gait.cycle_time: {low: 2, high: 6}",
                                                  f"    gait.cycle_time: {entry}").replace("fmus/", f"{ROOT}/fmus/"))
    r = cosim("design", scenario, "--out", tmp_path / "o", "--trials", 1)
    assert r.returncode == 2 and r.stderr.strip() == f"cosim: error: {message}" and not (tmp_path / "o").exists()


def test_an_unknown_key_in_the_space_is_one_line(tmp_path):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(SMALL.read_text().replace("    gait.cycle_time: {low: 2, high: 6}",
                                                  "    gait.cycle_tme: {low: 2, high: 6}").replace("fmus/", f"{ROOT}/fmus/"))
    r = cosim("design", scenario, "--out", tmp_path / "o", "--trials", 1)
    assert r.returncode == 2 and not (tmp_path / "o").exists()
    assert r.stderr.strip() == "cosim: error: design.space.gait.cycle_tme: gait.cycle_tme is not a scenario key (see `cosim schema`)"


def test_the_api_returns_the_trials_and_the_front(tmp_path, monkeypatch):
    import cosim as api

    monkeypatch.chdir(tmp_path)
    result = api.design(SMALL, {"design.seed": 5}, trials=2, workers=1)
    assert isinstance(result.trials, pd.DataFrame) and len(result.trials) == 2
    assert result.objectives == ["speed_m_s", "margin_m"] and set(result.pareto.columns) == set(result.trials.columns)
    assert list(tmp_path.iterdir()) == []  # nothing written unless asked


def test_without_optuna_the_command_says_how_to_get_it(tmp_path):
    """Optuna is an optional extra: without it, one line naming the install (sitecustomize hides
    it: a None in sys.modules is a module that cannot be imported)."""
    hide = tmp_path / "hide"
    hide.mkdir()
    (hide / "sitecustomize.py").write_text("import sys\nsys.modules['optuna'] = None\n")
    env = dict(os.environ, PYTHONPATH=str(hide) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = cosim("design", SMALL, "--out", tmp_path / "o", "--trials", 1, env=env)
    assert r.returncode == 2 and r.stderr.strip() == "cosim: error: cosim design needs Optuna: pip install -e '.[design]'"
    assert not (tmp_path / "o").exists()


def test_a_study_on_a_loopback_dask_cluster_is_the_same_study(tmp_path):
    """--executor dask: the workers are tasks on the cluster, sharing the study through Optuna's
    DaskStorage over the same DIR/study.db; a local --resume then continues it."""
    from dask.distributed import LocalCluster

    out = tmp_path / "study"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        r = cosim("design", SMALL, "--out", out, "--trials", 4, "--workers", 2, "--quiet", "--executor", "dask",
                  "--scheduler", cluster.scheduler_address)
    assert r.returncode in (0, 3), r.stderr
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials.number) == list(range(4)) and set(trials.state) == {"complete"}
    assert set(trials.stage) <= {"invalid", "unreachable", "plan", "ideal", "plant", "feasible"}
    assert trials.stage.ne("").all()
    keys = ["gait.cycle_time", "control.xed", "control.xsd", "gait.step_length"]
    assert not trials.duplicated(subset=keys).any()  # the two tasks' samplers drew different trials
    resumed = cosim("design", SMALL, "--out", out, "--trials", 1, "--workers", 1, "--quiet", "--resume")
    assert resumed.returncode in (0, 3), resumed.stderr
    assert len(pd.read_csv(out / "trials.csv")) == 5


def test_dask_needs_a_scheduler(tmp_path):
    r = cosim("design", SMALL, "--out", tmp_path / "o", "--trials", 1, "--executor", "dask")
    assert r.returncode == 2 and not (tmp_path / "o").exists()
    assert r.stderr.strip() == "cosim: error: --executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)"


def test_the_constraint_grades_a_trial_by_how_near_it_came_to_walking():
    """Feasible is 0; otherwise each stage short of a walk adds one, and within a stage a longer
    stand before a fall or a margin nearer the verdict's MIN_MARGIN is nearer (the sampler learns
    from the ordering)."""
    from cosim.filter.design import FALL_TIME_SCALE, Outcome
    from cosim.model.verdict import MIN_MARGIN

    def v(stage, **kw):
        return Outcome(stage, **kw).violation()

    assert v("feasible", margin_m=0.004) == 0.0
    worst_to_best = [v("invalid"), v("unreachable"), v("plan", margin_m=-0.3), v("plan", margin_m=-0.002),
                     v("ideal", lasted_s=1.0), v("ideal", lasted_s=40.0), v("fast", margin_m=-0.2),
                     v("fast", margin_m=-0.001), v("plant", lasted_s=0.0), v("plant", lasted_s=4.0),
                     v("plant", lasted_s=12.0), v("plant", lasted_s=1e6), v("plant", margin_m=-0.08),
                     v("plant", margin_m=-0.003), v("plant", margin_m=-0.0), v("plant", margin_m=0.5 * MIN_MARGIN)]
    assert all(a > b for a, b in zip(worst_to_best, worst_to_best[1:])) and worst_to_best[-1] > 0
    assert v("plant", margin_m=-0.001) == pytest.approx(0.01 + 0.49 * (0.001 + MIN_MARGIN) / 0.05)
    assert v("plant", lasted_s=0.0) == 1.0 and v("plant", lasted_s=FALL_TIME_SCALE) == pytest.approx(1 - 0.49 / 2)
    assert v("plan") == v("plan", margin_m=-1.0)  # no margin at all counts as the worst of its stage


def test_a_fall_is_graded_by_the_seconds_it_stood_not_the_share_of_its_pattern():
    """Falls as a paper_delay study once had them (docs/results/design.md at 59d0071): a gait at Tc
    3 s falls 4.1 s into its 12.6 s pattern (a third of it), one at Tc 13 s falls 11.8 s into its
    54.6 s (a fifth).  The slow one stood longer and is nearer a walk; the share would have ranked
    the fast one first."""
    from cosim.filter.design import Outcome

    fast, slow = Outcome("plant", lasted_s=4.1), Outcome("plant", lasted_s=11.8)
    assert slow.violation() < fast.violation()
    assert 4.1 / 12.6 > 11.8 / 54.6  # (what the share of the pattern would have said)
    # the grade depends on the seconds alone: the same stand grades the same at any cycle time
    assert Outcome("plant", lasted_s=6.0, speed_m_s=0.03).violation() == Outcome("plant", lasted_s=6.0,
                                                                                speed_m_s=0.003).violation()


def test_a_walk_that_fails_its_verdict_is_graded_by_how_far_past_its_limits_it_went():
    """The verdict's limits (cosim.model.verdict): a walk rejected for a slide keeps a positive
    margin; it is graded by the slide past 10 mm (a 12 mm slide nearer a walk than a 22 mm one),
    a tip by its turn past 5 degrees, and the worst of its criteria decides."""
    import math

    from cosim.filter.design import MARGIN_SCALE, TILT_SCALE, Outcome
    from cosim.model.verdict import SLIP_LIMIT, TILT_LIMIT

    def v(**kw):
        return Outcome("plant", **kw).violation()

    edge = v(margin_m=0.0008)
    assert edge == pytest.approx(0.01)  # within every limit (a wire past its limit, say)
    assert v(margin_m=0.0008, slip_m=0.0125) < v(margin_m=0.0008, slip_m=0.022)
    assert v(margin_m=0.0008, slip_m=SLIP_LIMIT) == edge  # at the limit is within it
    assert v(margin_m=0.0008, slip_m=0.022) == pytest.approx(0.01 + 0.49 * 0.012 / MARGIN_SCALE)
    tip = TILT_LIMIT + 0.1
    assert v(margin_m=0.002, tilt_rad=tip) == pytest.approx(0.01 + 0.49 * 0.1 / TILT_SCALE)
    # the worst criterion decides: a 2 mm margin outside with a 13 mm slide is the slide's 3 mm
    assert v(margin_m=-0.002, slip_m=0.013) == v(margin_m=0.001, slip_m=0.013)
    assert v(margin_m=-0.004, slip_m=0.013) == v(margin_m=-0.004)
    # the plant's soft contact's depth is not its verdict's: NaN there; on the fast path it counts
    assert Outcome("fast", margin_m=0.001, sole_m=-0.003).violation() > Outcome("fast", margin_m=0.001,
                                                                                sole_m=-0.0009).violation()
    assert math.isnan(Outcome("plant").sole_m)


def test_energy_per_metre_is_the_wires_power_integrated_over_the_distance():
    """Analytic: 2 W into one wire and 3 W into another for 4 s over 0.5 m is 40 J/m; actuators
    that report no power give NaN, and only the SMA scenarios make energy an objective."""
    import math

    import numpy as np

    from cosim.actuation.spec import actuator_specs
    from cosim.filter.design import _energy_per_metre, reports_power
    from cosim.scenario import load

    specs = actuator_specs(load(ROOT / "scenarios" / "sma_walker.yaml")["actuators"])
    t = np.linspace(0.0, 4.0, 401)
    table = {"time": t, **{f"{spec.instance}.power_out": np.full_like(t, 0.0) for spec in specs.values()}}
    table[f"{specs['knee_r'].instance}.power_out"] = np.full_like(t, 2.0)
    table[f"{specs['hip_l'].instance}.power_out"] = np.full_like(t, 3.0)
    assert _energy_per_metre(table, 0.5, specs) == pytest.approx(40.0)
    assert math.isnan(_energy_per_metre({"time": t}, 0.5, specs))
    assert reports_power(specs)
    assert not reports_power(actuator_specs(load(ROOT / "scenarios" / "paper_lag.yaml")["actuators"]))


def test_the_startup_trials_reach_tpe_and_a_bad_count_is_one_line(tmp_path):
    # design.startup_trials: TPE's random start, twice the space's keys where it is unset; 0 is
    # refused with the key named, before any study exists
    from cosim.filter.design import _sampler, search_space, startup_trials
    from cosim.scenario import load

    space = '{"control.xed": {"low": 0, "high": 0.03}, "control.xsd": {"low": 0, "high": 0.03}}'
    two = load(ROOT / "scenarios" / "paper_dc.yaml", [f"design.space={space}"])
    assert startup_trials(two["design"], search_space(two)) == 4
    default = load(ROOT / "scenarios" / "paper_dc.yaml")
    assert startup_trials(default["design"], search_space(default)) == 2 * len(search_space(default))
    given = load(ROOT / "scenarios" / "paper_dc.yaml", [f"design.space={space}", "design.startup_trials=7"])
    assert startup_trials(given["design"], search_space(given)) == 7
    assert _sampler("tpe", 1, 4)._n_startup_trials == 4
    r = cosim("design", ROOT / "scenarios" / "paper_dc.yaml", "--out", tmp_path / "o", "--trials", 1,
              "--set", "design.startup_trials=0")
    assert r.returncode == 2 and "design.startup_trials" in r.stderr and not (tmp_path / "o").exists()
