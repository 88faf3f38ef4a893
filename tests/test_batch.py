"""The batched FMU exchange (cosim/fmi/_batch.c) makes the master's calls from C: the same calls
in the same order on the same buffers, so everything it computes must be bit for bit what the
Python path computes (COSIM_NO_BATCH=1), for FMI 2.0 and 3.0, one joint or several per instance,
with and without the implicit coupling's derivatives; its failures and its crash trail must read
the same."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from cosim.actuation.spec import actuator_specs
from cosim.fmi import batch, instance
from cosim.fmi.instance import FmuRunError, Trail
from cosim.master.drives import FmuDrive
from cosim.master.reference import Reference
from cosim.master.wiring import build_actuators
from cosim.model.body import JOINTS

ROOT = Path(__file__).resolve().parents[1]
FMUS = ROOT / "fmus"


def test_the_extension_is_built_where_a_compiler_is():
    # an install without a C compiler skips it (optional extension); with gcc here, it must be there
    if shutil.which("gcc") is None and batch._batch is None:
        pytest.skip("no C compiler: the optional extension was not built")
    assert batch._batch is not None


LEG = {f"{part}_l": {"fmu": str(FMUS / "DCMotorLeg.fmu"), "instance": "leg_l",
                     "variables": {"theta_ref": f"q_set_{part}", "theta": f"q_{part}", "omega": f"w_{part}",
                                   "tau": f"torque_{part}"}} for part in ("hip", "knee", "ankle")}
CASES = {
    "DC, FMI 2.0": {j: {"fmu": str(FMUS / "DCMotorJoint.fmu"), "parameters": {"K_p": 50.0}} for j in JOINTS},
    "DC, FMI 3.0": {j: {"fmu": str(FMUS / "fmi3" / "DCMotorJoint.fmu"), "parameters": {"K_p": 50.0}} for j in JOINTS},
    "SMA, FMI 2.0": {j: {"fmu": str(FMUS / "SMAJointActuator.fmu")} for j in JOINTS},
    "SMA, FMI 3.0": {j: {"fmu": str(FMUS / "fmi3" / "SMAJointActuator.fmu")} for j in JOINTS},
    "one FMU for a leg": {**{j: {"fmu": str(FMUS / "DCMotorJoint.fmu")} for j in ("hip_r", "knee_r", "ankle_r")},
                          **LEG},
}


def drive_of(entries, coupling, paper):
    s, pattern = paper
    # each joint's entry: the scenario's (with the schema's defaults) changed as the case says
    defaults = s.scenario["actuators"]
    entries = {j: {**defaults[j], "parameters": {}, **e} for j, e in entries.items()}
    h = 1e-3
    reference = Reference.from_pattern(pattern, h)
    drive = FmuDrive(reference, build_actuators(actuator_specs(entries), max_step=h), 1, coupling)
    drive.reset(h)
    return drive


def exchanges(drive, steps=300, seed=1):
    """``steps`` communication points with joint states that wander (the same for every drive)."""
    rng = np.random.default_rng(seed)
    q_ref = drive.reference.q
    q, qd = q_ref[0].copy(), np.zeros(len(JOINTS))
    out = []
    for k in range(steps):
        q += 1e-3 * qd
        qd += rng.normal(0.0, 2.0, len(JOINTS))
        drive.exchange(q_ref[k], q, qd, 1e-3, q_ahead=q_ref[k + 10], tau_ahead=rng.normal(0.0, 0.3, len(JOINTS)))
        out.append(np.concatenate([drive.torque, drive.linear.stiffness, drive.linear.damping, drive.linear.rate,
                                   *[a.instance.output_values for a in drive.actuators],
                                   [a.instance.time for a in drive.actuators]]))
    return np.array(out)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("coupling", ["explicit", "implicit"])
def test_the_batch_computes_what_the_python_path_computes(case, coupling, paper, monkeypatch):
    batched = drive_of(CASES[case], coupling, paper)
    monkeypatch.setenv("COSIM_NO_BATCH", "1")
    plain = drive_of(CASES[case], coupling, paper)
    try:
        if batch._batch is None:
            pytest.skip("the optional extension was not built")
        assert batched._batch is not None and plain._batch is None  # each path is the one meant
        a, b = exchanges(batched), exchanges(plain)
        np.testing.assert_array_equal(a, b)
        assert np.ptp(a[:, :6], axis=0).min() > 0  # the torques did move
        if coupling == "implicit":
            # spring and damper: K, D from the FMUs (zero where a DC motor saturates)
            assert np.all(a[:, 6:18] <= 0) and np.all(a[0, 6:12] < 0)
            # the torque's drift over the step at held inputs: a wire's states move it, a PD has none
            drift = a[:, 18:24]
            assert np.abs(drift).max() > 0 if case.startswith("SMA") else np.all(drift == 0)
        assert a[-1, -1] == pytest.approx(0.3)  # each instance's clock advanced by the batch
    finally:
        batched.close()
        plain.close()


def _failures_of_both_paths(tmp_path, paper, monkeypatch, mode: str, joint: str) -> tuple[list, list, Path]:
    """A hostile DC joint (``mode`` at 0.05 s) on ``joint``, the others sound, through the batch
    and through the Python path: each path's FmuRunError message and crash trail."""
    from cosim.fmubuild.build import build_hostile

    fmu = build_hostile(ROOT / "modelica", tmp_path, "DCMotorJoint", mode, at_time=0.05)
    entries = {j: {"fmu": str(FMUS / "DCMotorJoint.fmu")} for j in JOINTS}
    entries[joint] = {"fmu": str(fmu)}
    messages, trails = [], []
    for flag in ("0", "1"):
        monkeypatch.setenv("COSIM_NO_BATCH", flag)
        trail = Trail()
        monkeypatch.setattr(instance, "TRAIL", trail)
        drive = drive_of(entries, "explicit", paper)
        try:
            assert (drive._batch is not None) == (flag == "0" and batch._batch is not None)
            with pytest.raises(FmuRunError) as failure:
                exchanges(drive, steps=100)
            messages.append(str(failure.value))
            trails.append(trail.describe())
        finally:
            drive.close()
    return messages, trails, fmu


def test_a_failing_step_reads_the_same_and_the_trail_says_where(tmp_path, paper, monkeypatch):
    messages, trails, fmu = _failures_of_both_paths(tmp_path, paper, monkeypatch, "step_error", "knee_l")
    assert messages[0] == messages[1]
    assert "(instance knee_l): the step failed at t = 0.05" in messages[0] and "doStep fails" in messages[0]
    assert trails[0] == trails[1] and trails[0].startswith(f"{fmu} (instance knee_l), last call doStep at t = 0.05")


def test_a_torque_that_is_not_finite_reads_the_same_and_names_its_joint(tmp_path, paper, monkeypatch):
    # the batch checks each torque where it writes it; the Python path checks them after the calls
    messages, _, _ = _failures_of_both_paths(tmp_path, paper, monkeypatch, "nan", "ankle_r")
    assert messages[0] == messages[1]
    assert "(instance ankle_r): the torque of ankle_r is not finite (nan) at t = 0.05" in messages[0]


def test_the_batch_refuses_a_signal_row_of_another_width(paper):
    if batch._batch is None:
        pytest.skip("the optional extension was not built")
    drive = drive_of(CASES["DC, FMI 2.0"], "explicit", paper)
    try:
        q = drive.reference.q[0]
        assert drive._batch.exchange(1e-3, False, (q, q, np.zeros(len(JOINTS)))) is True
        with pytest.raises(ValueError, match="row 2 is not 6 float64"):
            drive._batch.exchange(1e-3, False, (q, q, np.zeros(5)))
        with pytest.raises(TypeError):
            drive._batch.exchange(1e-3, False, [q, q, q])
    finally:
        drive.close()


@pytest.mark.parametrize("path", ["SMAJointStandalone.fmu", "fmi3/SMAJointStandalone.fmu"])
def test_a_series_is_the_python_loop_of_set_get_and_step(path):
    # the fast path's standalone actuator run: one instance through its inputs, row by row
    from cosim.fmi.fmu import open_fmu

    if batch._batch is None:
        pytest.skip("the optional extension was not built")
    rng = np.random.default_rng(2)
    rows = np.column_stack([0.3 * np.sin(np.linspace(0, 6, 400)), rng.normal(0.0, 0.2, 400)])
    results = []
    for batched in (True, False):
        inst = instance.FmuInstance(open_fmu(FMUS / path), "real", ["theta_ref", "tau_load"], ["theta"],
                                    {"cs_max_step": 1e-3, "I_e": 1e-3})
        inst.reset()
        if batched:
            out = batch.InstanceBatch.of_one(inst).series(rows, 5e-3)[:, 0]
        else:
            out = np.zeros(len(rows))
            for k, row in enumerate(rows):
                inst.input_values[:] = row
                inst.set_inputs()
                out[k] = inst.outputs()[0]
                inst.step(5e-3, push_inputs=False)
        results.append((out, inst.time))
        inst.close()
    np.testing.assert_array_equal(results[0][0], results[1][0])
    assert results[0][1] == results[1][1] == pytest.approx(2.0)
    assert np.ptp(results[0][0]) > 0.05  # the joint moved
