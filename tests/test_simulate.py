"""`cosim simulate`: ideal tracking, the simulated motion's ZMP against the centre of pressure,
the outputs, and bad mappings on the command line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import PAPERS_SET

from cosim.master.runs import simulate_pattern
from cosim.model.body import JOINTS
from cosim.model.motion import FLAT_FOOT_PITCH, cop_zmp_rms, trace_motion
from cosim.plant.urdf import contact_radius

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ideal_walk(paper, tmp_path_factory):
    s, pattern = paper
    return simulate_pattern(s, pattern, None, time_step=1e-3, output_every=5,
                            work=tmp_path_factory.mktemp("ideal"))


def test_ideal_tracking_walks_the_planned_distance(paper, ideal_walk):
    s, pattern = paper
    assert ideal_walk.result.status == "ok"
    planned = pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0]
    walked = ideal_walk.table["base_x"][-1] - ideal_walk.table["base_x"][0]
    assert walked == pytest.approx(planned, rel=0.05)
    assert np.max(np.abs(ideal_walk.table["trunk_pitch"])) < 0.1


def test_cop_agrees_with_the_kinematic_zmp_in_single_support(paper, ideal_walk):
    s, _ = paper
    motion = trace_motion(s.body, ideal_walk.table)
    rms = cop_zmp_rms(ideal_walk.table, motion)
    assert rms < 0.1 * s.body.foot_length, rms


def test_the_plants_centre_of_pressure_lies_in_its_support_polygon(paper, ideal_walk):
    """The CoP is a weighted mean of the points the floor pushes, so the support, which counts
    every one of them however lightly loaded (a flat foot from heel to toe), contains it at every
    sample a foot touches: a rule that dropped a lightly loaded foot let it fall outside."""
    s, _ = paper
    motion = trace_motion(s.body, ideal_walk.table)
    cop, lo, hi = ideal_walk.table["zmp_cop_x"], motion["support_min_x"], motion["support_max_x"]
    on = np.isfinite(lo) & np.isfinite(cop)
    assert on.mean() > 0.99
    # a flat foot (pitched within FLAT_FOOT_PITCH) counts from its heel to its toe; on one corner's
    # contact sphere, whose centre stands over the corner, the floor pushes up to the radius times
    # the pitch's sine beyond it (14 um on this robot; measured 21 um with the foot's pose as the
    # trace rebuilds it): twice that bound
    overhang = 2 * contact_radius(s.body) * np.sin(FLAT_FOOT_PITCH)
    assert np.all(cop[on] >= lo[on] - overhang) and np.all(cop[on] <= hi[on] + overhang)


def test_cli_bad_mapping_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "cosim", "simulate", "scenarios/paper.yaml", "--out", str(out),
                          "--set", "actuators.knee_r.variables.tau=torque"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 2
    assert "SMAJointActuator.fmu: has no variable 'torque'" in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_cosim_simulate_writes_every_output(tmp_path):
    out = tmp_path / "sim"
    run = subprocess.run([sys.executable, "-m", "cosim", "simulate", "scenarios/paper.yaml", "--mode", "ideal",
                          *PAPERS_SET, "--set", "gait.cycles=1", "--set", "plant.gif_fps=5", "--out", str(out)],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    for name in ("trace.csv", "segments.csv", "summary.json", "trajectories.png", "zmp.png", "simulation.csv",
                 "torques.png", "joints.png", "segments.png", "zmp_simulated.png", "walk.gif", "biped.urdf"):
        assert (out / name).is_file(), name
    import json

    import pandas as pd

    sim = pd.read_csv(out / "simulation.csv")
    for column in ["zmp_cop_x", "fallen", "contact_r_fx", "contact_l_fy", "zmp_x", "margin"] + \
            [f"{j}_ref" for j in JOINTS] + list(JOINTS) + [f"tau_{j}" for j in JOINTS]:
        assert column in sim.columns, column
    summary = json.loads((out / "summary.json").read_text())["simulation"]
    assert summary["status"] == "ok" and set(summary["max_abs_torque_Nm"]) == set(JOINTS)
    assert summary["max_abs_torque_Nm"]["knee_r"] == pytest.approx(sim["tau_knee_r"].abs().max())




def test_an_fmu_warning_reaches_stderr_and_the_summary(tmp_path):
    """An SMA FMU whose temperature limit lies below its start temperature warns (its C core logs a
    state outside its declared range): the warning goes to Python's logging (cosim.fmu.<instance>),
    hence to stderr, and into summary.json; --log-level error silences stderr, not the summary."""
    import json

    args = [sys.executable, "-m", "cosim", "simulate", "scenarios/paper.yaml", *PAPERS_SET, "--set", "gait.cycles=1",
            "--set", "actuators.knee_r.parameters.T_max=290", "--set", "plant.gif=false"]
    run = subprocess.run(args + ["--out", str(tmp_path / "a")], cwd=ROOT, capture_output=True, text=True)
    line = "SMAJointActuator.fmu: SMAJointActuator: state T = 293.15 is above its declared max 290 at t = 0 s"
    assert f"cosim: cosim.fmu.knee_r: WARNING: {line}" in run.stderr.splitlines(), run.stderr
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())["simulation"]
    assert f"knee_r: {line}" in summary["fmu_warnings"]
    quiet = subprocess.run([sys.executable, "-m", "cosim", "--log-level", "error", *args[3:], "--out", str(tmp_path / "b")],
                           cwd=ROOT, capture_output=True, text=True)
    assert "WARNING" not in quiet.stderr
    assert f"knee_r: {line}" in json.loads((tmp_path / "b" / "summary.json").read_text())["simulation"]["fmu_warnings"]
