"""The walking-pattern filter: choice, consistency with single runs, sizing, verdicts, resume,
executors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import DELAY_IDEAL, FROM_REST, FROM_REST_XED, FROM_REST_XSD, PAPERS

from cosim.filter import (Status, absolute_fmus, best_of, evaluate_candidate, grid_values, speed_limit, sweep,
                          with_cycle_time)
from cosim.model.body import JOINTS
from cosim.scenario import load
from cosim.pipeline import simulate
from cosim.commands.pattern import run_pattern

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"
COARSE = ["filter.resolution=0.02", *PAPERS]  # 4 x 4 candidates, the paper's polygon (helpers)
LAG = [f"actuators.{j}.fmu=fmus/FirstOrderLagJoint.fmu" for j in JOINTS]


@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)  # scenarios name FMUs relative to the project root


@pytest.fixture(scope="module")
def coarse_rows():
    os.chdir(ROOT)
    scenario = load(PAPER, COARSE)
    grid = grid_values(0.12, 0.02)
    return scenario, sweep(scenario, [(float(a), float(b)) for a in grid for b in grid], workers=2, progress=False)


# ---------------------------------------------------------------- the filter's choice and consistency

def test_grid_runs_from_zero_to_half_the_step():
    assert list(grid_values(0.12, 0.005)) == pytest.approx([i * 0.005 for i in range(13)])
    assert list(grid_values(0.12, 0.025)) == pytest.approx([0, 0.025, 0.05])



def test_the_choice_is_the_largest_recorded_margin(coarse_rows):
    _, rows = coarse_rows
    fake = [replace(r) for r in rows]
    planned = [r for r in fake if r.status != "unreachable"]
    for k, r in enumerate(planned):  # mark some candidates stable with known margins
        r.status, r.margin_real_m = Status.STABLE, 0.001 * (k % 5)
    chosen = best_of(fake)
    assert chosen.margin_real_m == max(r.margin_real_m for r in fake if r.status == "stable")
    assert best_of([replace(r, status=Status.UNSTABLE_REAL) for r in rows]) is None


def test_recorded_planned_margin_equals_a_cosim_pattern_run(coarse_rows, tmp_path):
    scenario, rows = coarse_rows
    checked = 0
    for r in rows:
        if r.status == "unreachable":
            continue
        summary = run_pattern(scenario, tmp_path / f"p{checked}", r.xed_m, r.xsd_m)
        assert r.margin_planned_m == summary["min_margin_m"]
        checked += 1
        if checked == 3:
            break
    assert checked == 3


def test_plant_mode_candidate_equals_a_cosim_simulate_run(tmp_path):
    overrides = FROM_REST + ["filter.real_trajectory=plant", "plant.gif=false"]
    scenario = load(PAPER, overrides)
    row = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, FROM_REST_XED, FROM_REST_XSD)
    sim = simulate(scenario, tmp_path / "sim", FROM_REST_XED, FROM_REST_XSD)["simulation"]
    assert row.status in ("fallen", "stable", "unstable_real")
    if row.status == "fallen":
        assert sim["fallen"] and f"at t = {sim['end_time_s']:.3f} s" in row.reason
    else:
        assert row.margin_real_m == pytest.approx(sim["margin_m"], abs=1e-12)
        assert (row.status == "stable") == sim["stable"]


def test_a_plant_candidate_with_no_wire_to_size_runs_the_co_simulation_alone(monkeypatch, tmp_path):
    # DC joints: nothing to size and no wire drive to preview the torque, so the plant stage is the
    # candidate's one PyBullet run, as `cosim simulate` runs it (an ideal-tracking run first would
    # fail this test), and the walk's own torques are its largest; the same walk and margin
    import cosim.filter.candidate as candidate

    scenario = load(ROOT / "scenarios" / "paper_dc.yaml",
                    ["gait.cycle_time=6", "gait.step_length=0.06", "gait.double_support_fraction=0.2",
                     "gait.feet=flat", "gait.cycles=1.5", "filter.real_trajectory=plant", "plant.gif=false"])

    def no_ideal_tracking(*_):
        raise AssertionError("an ideal-tracking run before the co-simulation")

    monkeypatch.setattr(candidate, "pattern_torques", no_ideal_tracking)
    row = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, 0.02, 0.01)
    assert row.status in (Status.STABLE, Status.UNSTABLE_REAL), row.reason
    assert row.timing["torques_s"] == 0.0
    sim = simulate(scenario, tmp_path / "sim", 0.02, 0.01)["simulation"]
    assert row.margin_real_m == pytest.approx(sim["margin_m"], abs=1e-12)
    table = pd.read_csv(tmp_path / "sim" / "simulation.csv")
    for j in JOINTS:
        assert 0 < row.max_torque_Nm[j] <= table[f"tau_{j}"].abs().max() * (1 + 1e-9), j  # the CSV keeps 10 digits


def test_a_fall_of_such_a_candidate_is_the_gaits_where_ideal_tracking_falls_too():
    # the paper's heel-to-toe support calls the paper's best at Tc 12 stable, and ideal tracking
    # falls (docs/judges.md): with DC joints the co-simulation runs first and falls, and the
    # ideal-tracking run made after it says the gait fell, as when that run came first
    scenario = load(ROOT / "scenarios" / "paper_dc.yaml", ["gait.cycle_time=12", "evaluation.support_polygon=feet",
                                                          "filter.real_trajectory=plant", "plant.gif=false"])
    row = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, scenario.xed, scenario.xsd)
    assert row.status is Status.TRACKING_FAILED and row.reason.startswith("ideal tracking: fallen"), row.reason
    assert row.timing["actuators_s"] > 0 and row.timing["torques_s"] > 0  # both ran
    fell_at = float(row.reason.split("fallen at t = ")[1].split(" s")[0])  # the fall the reason reports
    assert row.lasted_s == pytest.approx(fell_at, abs=5e-4) and 0 < row.lasted_s < 4.2 * 12  # (the pattern's 50.4 s)


# ---------------------------------------------------------------- verdicts

def test_a_far_too_short_cycle_time_ends_with_the_too_fast_verdict(tmp_path):
    out = tmp_path / "fast"
    run = subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(out), "--quiet",
                          "--set", "gait.cycle_time=0.4", "--set", "filter.resolution=0.02"],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 3, run.stderr
    assert "TOO FAST" in run.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"] == "too_fast" and summary["best"] is None
    assert (out / "surface.csv").is_file() and (out / "surface.png").is_file()


def test_speed_limit_is_stable_at_the_limit_and_not_just_below(tmp_path):
    # the delay's idealisation on the paper's gait (helpers): stable at 8 s, not at 6 s
    overrides = ["filter.resolution=0.0125", "filter.speed_limit.min_cycle_time=4.0",
                 "filter.speed_limit.max_cycle_time=8.0", "filter.speed_limit.tolerance=1.5", *PAPERS, *DELAY_IDEAL]
    scenario = load(ROOT / "scenarios" / "paper_delay.yaml", overrides)
    summary = speed_limit(scenario, tmp_path / "limit", workers=2)
    limit = summary["speed_limit"]["cycle_time_s"]
    below = summary["speed_limit"]["unstable_below_s"]
    assert summary["best"] is not None and 4.0 < limit <= 8.0
    assert limit - below <= 1.5
    grid = grid_values(0.12, 0.0125)
    candidates = [(float(a), float(b)) for a in grid for b in grid]
    at = sweep(with_cycle_time(scenario, limit), candidates, workers=2, progress=False)
    under = sweep(with_cycle_time(scenario, below), candidates, workers=2, progress=False)
    assert best_of(at) is not None and best_of(under) is None


# ---------------------------------------------------------------- resume and executors

def _surface(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "surface.csv")


def test_resume_after_a_kill_gives_the_uninterrupted_result(tmp_path):
    whole = tmp_path / "whole"
    assert subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(whole), "--quiet",
                           "--set", "filter.resolution=0.02", "--workers", "2"], cwd=ROOT).returncode in (0, 3)
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(cut), "--quiet",
                             "--set", "filter.resolution=0.02", "--workers", "1"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    journal = cut / "candidates.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and (not journal.exists() or len(journal.read_text().splitlines()) < 6):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(journal.read_text().splitlines())
    assert 6 <= done < 16 and not (cut / "surface.csv").exists()
    # without --resume the sweep refuses to overwrite what was computed
    again = subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(cut), "--quiet",
                            "--set", "filter.resolution=0.02"], cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(cut), "--quiet",
                              "--resume", "--set", "filter.resolution=0.02"], cwd=ROOT, capture_output=True, text=True)
    assert resumed.returncode in (0, 3), resumed.stderr
    assert len(journal.read_text().splitlines()) == 16  # only the missing candidates were computed
    pd.testing.assert_frame_equal(_surface(cut), _surface(whole))


def test_dask_local_cluster_gives_exactly_the_pools_results(coarse_rows):
    from dask.distributed import LocalCluster

    scenario, pool_rows = coarse_rows
    grid = grid_values(0.12, 0.02)
    candidates = [(float(a), float(b)) for a in grid for b in grid]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        dask_rows = sweep(scenario, candidates, executor="dask", scheduler=cluster.scheduler_address, progress=False)
    key = lambda r: (r.xed_m, r.xsd_m)  # noqa: E731
    a = [r.row() for r in sorted(pool_rows, key=key)]
    b = [r.row() for r in sorted(dask_rows, key=key)]
    assert json.dumps(a) == json.dumps(b)


@pytest.mark.parametrize("judge", ["standalone", "chain"])
def test_any_actuator_fmu_takes_part_in_the_filter(judge):
    rows = {}
    for name, fmu in (("dc", "fmus/DCMotorJoint.fmu"), ("lag", "fmus/FirstOrderLagJoint.fmu")):
        scenario = load(PAPER, [f"actuators.{j}.fmu={fmu}" for j in JOINTS] + FROM_REST +
                        [f"filter.real_trajectory={judge}"])
        rows[name] = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, FROM_REST_XED, FROM_REST_XSD)
    for row in rows.values():  # judged by its real motion (its lowest sole is the first thing read)
        assert row.status in ("stable", "unstable_real") and np.isfinite(row.min_sole_height_m), row.reason
    assert math.isnan(rows["dc"].response_time_s["knee_r"])       # a motor has no wire to size
    assert rows["lag"].response_time_s["knee_r"] > 0.5              # the lag is Eq 17 of the sized wire
    assert rows["dc"].min_sole_height_m != rows["lag"].min_sole_height_m  # each FMU's own real motion


def test_a_bad_actuator_mapping_stops_the_sweep_before_it_starts(tmp_path):
    out = tmp_path / "bad"
    run = subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(out), "--quiet",
                          "--set", "actuators.hip_l.fmu=fmus/Nowhere.fmu"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 2 and "fmus/Nowhere.fmu: no such FMU" in run.stderr
    assert not out.exists()


def test_an_unforeseen_failure_is_recorded_and_the_sweep_goes_on(monkeypatch):
    import cosim.filter.candidate as filt

    scenario = load(PAPER, COARSE)

    def broken(*args, **kwargs):
        raise RuntimeError("the physics engine went away")

    monkeypatch.setattr(filt, "pattern_torques", broken)
    rows = sweep(scenario, [(0.0, 0.0), (0.02, 0.0), (0.04, 0.0)], workers=1, progress=False)
    assert len(rows) == 3
    failed = [r for r in rows if r.status == "error"]
    assert failed and all("the physics engine went away" in r.reason for r in failed)


def test_ctrl_c_stops_cleanly_and_resume_finishes(tmp_path):
    """Ctrl-C in mid-sweep: the sweep is held after its 6th journaled candidate (COSIM_HOLD_SWEEP,
    an observer of the parent) and interrupted there, so the test waits on an event, not a race
    against the sweep's speed; the journal then holds exactly those 6, and --resume does the rest."""
    out = tmp_path / "interrupted"
    held = tmp_path / "held"
    env = dict(os.environ, COSIM_HOLD_SWEEP=f"6:{held}")
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(out), "--quiet",
                             "--set", "filter.resolution=0.02", "--workers", "2"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    journal = out / "candidates.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and not held.exists() and proc.poll() is None:
        time.sleep(0.05)
    assert held.exists(), f"the sweep never reached its hold (exit {proc.poll()})"
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err and "--resume" in err
    assert err.strip().splitlines()[-1].startswith("cosim: interrupted")
    assert len(journal.read_text().splitlines()) == 6 and not (out / "surface.csv").exists()
    resumed = subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(out), "--quiet",
                              "--resume", "--set", "filter.resolution=0.02"], cwd=ROOT, capture_output=True, text=True)
    assert resumed.returncode in (0, 3) and (out / "surface.csv").is_file()
    assert len(pd.read_csv(out / "surface.csv")) == 16


def test_a_malformed_sweep_hold_is_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(tmp_path / "o"), "--quiet",
                             "--set", "filter.resolution=0.02"], cwd=ROOT, capture_output=True, text=True,
                            env=dict(os.environ, COSIM_HOLD_SWEEP="six"))
    assert result.returncode == 2 and result.stderr.strip() == \
        "cosim: error: COSIM_HOLD_SWEEP='six': expected N:PATH"


def test_fast_path_and_full_cosimulation_agree_at_the_papers_best_pattern_with_the_delay():
    """The paper's actuator model (a pure delay of Eq 17's time), its best pattern at Tc = 3 s:
    the fast path's rebuilt real motion and the full co-simulation give the same verdict."""
    scenario = load(ROOT / "scenarios" / "paper_delay.yaml", PAPERS)
    data = absolute_fmus(scenario.data)
    fast = evaluate_candidate(data, scenario.source, 0.025, 0.015)
    plant_scenario = load(ROOT / "scenarios" / "paper_delay.yaml", ["filter.real_trajectory=plant", "plant.gif=false",
                                                                    *PAPERS])
    plant = evaluate_candidate(absolute_fmus(plant_scenario.data), plant_scenario.source, 0.025, 0.015)
    assert fast.status in ("stable", "unstable_real") and plant.status in ("stable", "unstable_real", "fallen")
    assert (fast.status == "stable") == (plant.status == "stable")
    assert fast.response_time_s["knee_r"] == pytest.approx(plant.response_time_s["knee_r"])  # the same sizing
