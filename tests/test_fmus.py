"""The actuator FMUs: standard (fmpy validate, libcosim), current, and right (solve_ivp, Eq 17)."""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.fmi.fmu import FmuError, open_fmu
from cosim.fmubuild import build as fmubuild
from cosim.fmi.instance import FmuInstance, FmuRunError
from sma_reference import eq17_time_constant, standalone_rhs, stress

ROOT = Path(__file__).resolve().parents[1]
FMUS = ROOT / "fmus"
MODELS = fmubuild.package_models(ROOT / "modelica")  # the FMUs the build makes, read from the package
ALL_FMUS = [fmubuild.fmu_path(FMUS, m, v) for m in MODELS for v in fmubuild.FMI_VERSIONS]
STANDALONE = {"2.0": FMUS / "SMAJointStandalone.fmu", "3.0": FMUS / "fmi3" / "SMAJointStandalone.fmu"}


def parameters_of(interface, **overrides) -> dict[str, float]:
    p = {n: float(v.start) for n, v in interface.variables.items() if v.causality == "parameter"}
    p.update(overrides)
    return p


# ---------------------------------------------------------------- build and staleness

def test_committed_fmus_are_current_with_their_sources():
    # this is the check CI relies on: an edit of modelica/ or of the build without a rebuild fails here
    assert fmubuild.check(ROOT / "modelica", FMUS) == []
    run = subprocess.run([sys.executable, "-m", "cosim", "fmus", "check"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_the_build_reads_its_models_from_the_package(tmp_path):
    """The FMUs are the package's models that are neither partial nor another model's component;
    a model added to the package is one more."""
    assert MODELS == ["SMAJointActuator", "SMAJointStandalone", "SMAWormJoint", "SMAWormStandalone",
                      "FirstOrderLagJoint", "FirstOrderLagStandalone", "TransportDelayJoint",
                      "TransportDelayStandalone", "DCMotorJoint", "DCMotorLeg"]  # not DrivenWire, a component
    text = (ROOT / "modelica" / "SMAActuators.mo").read_text()
    first, rest = text.split("\n", 1)  # the package's own line; its annotation closes it, so the model goes first
    added = first + "\n  model SlowLagJoint \"A user's variant\"\n    extends FirstOrderLagJoint;\n  end SlowLagJoint;\n" + rest
    (tmp_path / "SMAActuators.mo").write_text(added)
    assert fmubuild.package_models(tmp_path) == ["SlowLagJoint"] + MODELS


def test_build_then_edit_makes_every_fmu_stale(tmp_path):
    modelica = tmp_path / "modelica"
    shutil.copytree(ROOT / "modelica", modelica)
    manifest = fmubuild.build(modelica, tmp_path / "fmus")
    assert len(manifest["fmus"]) == len(MODELS) * len(fmubuild.FMI_VERSIONS)
    assert set(manifest["tools"]) >= {"pymoca", "casadi", "gcc", "python"}
    assert fmubuild.check(modelica, tmp_path / "fmus") == []
    # a rebuild of the same sources gives the same archives (fixed timestamps, same compiler)
    again = fmubuild.build(modelica, tmp_path / "fmus2")
    assert [r["fmu_sha256"] for r in again["fmus"]] == [r["fmu_sha256"] for r in manifest["fmus"]]
    source = modelica / "SMAActuators.mo"
    source.write_text(source.read_text().replace("= 150 \"convection coefficient (paper appendix)\"",
                                                 "= 160 \"convection coefficient (paper appendix)\"", 1))
    problems = fmubuild.check(modelica, tmp_path / "fmus")
    assert len(problems) == len(MODELS) * len(fmubuild.FMI_VERSIONS)
    assert all("stale" in p for p in problems)
    run = subprocess.run([sys.executable, "-m", "cosim", "fmus", "check", "--modelica", str(modelica),
                          "--fmus", str(tmp_path / "fmus")], capture_output=True, text=True)
    assert run.returncode == 1 and "stale" in run.stderr


def test_a_tampered_fmu_is_reported(tmp_path):
    shutil.copytree(FMUS, tmp_path / "fmus")
    target = tmp_path / "fmus" / "DCMotorJoint.fmu"
    target.write_bytes(target.read_bytes() + b"\0")
    problems = fmubuild.check(ROOT / "modelica", tmp_path / "fmus")
    assert len(problems) == 1 and "DCMotorJoint.fmu" in problems[0] and "differs" in problems[0]


# ---------------------------------------------------------------- standard conformance

@pytest.mark.parametrize("path", ALL_FMUS, ids=lambda p: str(p.relative_to(FMUS)))
def test_fmpy_validate_finds_no_problem(path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(path)) == []


def test_libcosim_loads_and_steps_every_fmi2_build():
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=int(1e6))  # 1 ms, in ns
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    override = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=override)
    slaves = {}
    for model in MODELS:
        index = execution.add_local_slave(local_slave=CosimLocalSlave(
            fmu_path=str(FMUS / f"{model}.fmu"), instance_name=model))
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(slave_index=index)}
        slaves[model] = (index, refs)
    index, refs = slaves["SMAJointStandalone"]
    override.slave_real_values(index, [refs["theta_ref"]], [0.2])
    for model in ("SMAJointActuator", "FirstOrderLagJoint", "DCMotorJoint"):
        i, r = slaves[model]
        override.slave_real_values(i, [r["theta_ref"]], [0.2])
    # the worm-gear joint's defaults: a 5.7 mrad half stroke; asked to 4 mrad, wire_a heats
    worm, worm_refs = slaves["SMAWormStandalone"]
    override.slave_real_values(worm, [worm_refs["theta_ref"], worm_refs["theta_ref_ahead"]], [0.004, 0.004])
    assert execution.simulate_until(target_time=int(0.5e9))
    libcosim = observer.last_real_values(slave_index=index, variable_references=[refs["theta"], refs["T_out"]])
    libcosim_worm = observer.last_real_values(slave_index=worm, variable_references=[worm_refs["theta"],
                                                                                     worm_refs["T_a"]])
    # the DC motor's PD: theta = theta_ref = 0.2, theta = omega = 0 held -> tau = K_p * 0.2 = 1.0 (its limit)
    i, r = slaves["DCMotorJoint"]
    assert observer.last_real_values(slave_index=i, variable_references=[r["tau"]]) == pytest.approx([1.0])

    # FMPy on the same binary, same steps: the two importers give the same numbers
    inst = FmuInstance(open_fmu(STANDALONE["2.0"]), "fmpy", ["theta_ref"], ["theta", "T_out"])
    inst.reset()
    inst.input_values[:] = [0.2]
    for _ in range(500):
        inst.step(1e-3)
    assert libcosim == pytest.approx(list(inst.outputs()), rel=1e-12)
    assert libcosim[1] > 330  # the wire did heat
    inst.close()
    inst = FmuInstance(open_fmu(FMUS / "SMAWormStandalone.fmu"), "fmpy", ["theta_ref", "theta_ref_ahead"],
                       ["theta", "T_a"])
    inst.reset()
    inst.input_values[:] = [0.004, 0.004]
    for _ in range(500):
        inst.step(1e-3)
    assert libcosim_worm == pytest.approx(list(inst.outputs()), rel=1e-12, abs=1e-15)
    assert libcosim_worm[1] > 300 and libcosim_worm[0] > 0.001  # wire_a heated and turned the joint
    inst.close()


# ---------------------------------------------------------------- against an independent solution

# (theta_ref, duration): heated past A_f, then reversals inside the major loop (cooling part way,
# heating part way, cooling part way), then cooled most of the way back.  (Not all the way: at
# xi = 1 the drive's law switches to holding the wire at the edge of the heating branch, a jump
# in the voltage that a fixed-step RK4 crosses with a first-order error of a few 1e-6.)
HEAT_COOL = [(10.0, 2.0), (0.10, 1.5), (0.18, 1.0), (0.14, 1.0), (0.03, 4.0)]
HEAT_COOL_SETTINGS = dict(K_i=0.0, preview_time=0.0, cs_max_step=3e-6)  # fixed-step RK4 is first order across the model's switches
OUTPUT_STEP = 0.01


@pytest.fixture(scope="module")
def heat_cool_reference():
    p = parameters_of(open_fmu(STANDALONE["2.0"]), **HEAT_COOL_SETTINGS)
    x = [p["T_inf"], 1.0, 0.0, 0.0, 0.0]
    rows = []
    for theta_ref, duration in HEAT_COOL:
        times = np.arange(1, int(round(duration / OUTPUT_STEP)) + 1) * OUTPUT_STEP
        sol = solve_ivp(standalone_rhs(lambda t, r=theta_ref: r, 0.0, p), (0, duration), x, method="DOP853",
                        rtol=1e-10, atol=1e-10, t_eval=times, max_step=1e-3)
        assert sol.success
        for T, xi, _, theta, _ in sol.y.T:
            rows.append([T, xi, stress(T, xi, theta, p), theta])
        x = sol.y[:, -1]
    return np.array(rows)


def run_heat_cool(path: Path, kind: str) -> np.ndarray:
    inst = FmuInstance(open_fmu(path), "cycle", ["theta_ref", "theta_ref_ahead", "tau_load"],
                       ["T_out", "xi_out", "sigma_out", "theta"], HEAT_COOL_SETTINGS, kind=kind,
                       max_step=HEAT_COOL_SETTINGS["cs_max_step"])
    inst.reset()
    rows = []
    for theta_ref, duration in HEAT_COOL:
        inst.input_values[:] = [theta_ref, theta_ref, 0.0]
        for _ in range(int(round(duration / OUTPUT_STEP))):
            inst.step(OUTPUT_STEP)
            rows.append(inst.outputs().copy())
    inst.close()
    return np.array(rows)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_heating_cooling_cycle_matches_solve_ivp(heat_cool_reference, version):
    # stress-shifted kinetics, minor loops, latent heat and the drive, against the equations
    # written again in numpy (tests/sma_reference.py)
    fmu = run_heat_cool(STANDALONE[version], "cs")
    ref = heat_cool_reference
    # error relative to each variable's range over the cycle (T, xi, sigma, theta)
    error = np.max(np.abs(fmu - ref), axis=0) / np.ptp(ref, axis=0)
    assert np.all(error <= 1e-6), error
    # fully austenite, then mostly martensite again
    assert ref[:, 1].min() < 1e-6 and ref[-1, 1] > 0.8
    assert ref[:, 3].max() > 0.2  # the recovered strain turned the joint
    # the reversals happened inside the loop: at the ends of the three middle segments xi is
    # partly transformed, and it moved up, down, up (cooling, heating, cooling part way)
    ends = np.cumsum([int(round(d / OUTPUT_STEP)) for _, d in HEAT_COOL])[:4] - 1
    xi = ref[ends, 1]
    assert np.all((xi[1:] > 0.05) & (xi[1:] < 0.95)), xi
    assert xi[1] > xi[0] and xi[2] < xi[1] and xi[3] > xi[2], xi


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_model_exchange_integrated_by_the_master_equals_co_simulation(version):
    # same RK4 and substep rule on both sides: the master's ME integration reproduces the FMU's CS
    traces = []
    for kind in ("cs", "me"):
        inst = FmuInstance(open_fmu(STANDALONE[version]), kind, ["theta_ref", "tau_load"], ["theta", "T_out", "xi_out"],
                           {"cs_max_step": 1e-3}, kind=kind, max_step=1e-3)
        inst.reset()
        traces.append(drive(inst, steps=600))
        inst.close()
    np.testing.assert_allclose(traces[1], traces[0], rtol=1e-12, atol=1e-12)
    assert np.ptp(traces[0][:, 0]) > 0.05  # the joint moved


def test_hysteresis_follows_the_stress_shifted_major_loop_and_shifted_minor_branches(heat_cool_reference):
    T, xi, sigma = heat_cool_reference[:, 0], heat_cool_reference[:, 1], heat_cool_reference[:, 2]
    p = parameters_of(open_fmu(STANDALONE["2.0"]))
    A_s, A_f, M_s, M_f = p["A_s"], p["A_f"], p["M_s"], p["M_f"]
    z_A, z_M = T - np.maximum(sigma, 0) / p["C_A"], T - np.maximum(sigma, 0) / p["C_M"]
    n = np.cumsum([int(round(d / OUTPUT_STEP)) for _, d in HEAT_COOL])
    heating, cooling, reheating = slice(0, n[0]), slice(n[0], n[1]), slice(n[1], n[2])

    # the major loop: while transforming from cold (and, after the first reversal, back from full
    # austenite) xi is the Liang-Rogers cosine of the stress-shifted temperature z = T - sigma/C
    def branch(z, start, finish):
        phase = np.clip((z - start) / (finish - start), 0, 1)
        return 0.5 * (np.cos(np.pi * phase) + 1)

    partial = (xi > 1e-4) & (xi < 1 - 1e-4)
    on_heating = partial[heating]
    assert on_heating.sum() > 10
    assert np.max(np.abs(xi[heating][on_heating] - branch(z_A[heating][on_heating], A_s, A_f))) < 1e-4
    on_cooling = partial[cooling] & (np.arange(cooling.stop - cooling.start) < np.argmax(xi[cooling] > 0.5))
    assert on_cooling.sum() > 5
    assert np.max(np.abs(xi[cooling][on_cooling] - branch(z_M[cooling][on_cooling], M_f, M_s))) < 1e-4
    # the stress shift is real here: the wire transformed at 80 to 200 MPa, 6 to 15 K above A_s
    assert np.max(T[heating][on_heating] - z_A[heating][on_heating]) > 10
    # no transformation before the branch: martensite below the shifted A_s on heating from cold
    assert np.all(xi[heating][z_A[heating] < A_s - 0.1] == pytest.approx(1.0, abs=1e-9))
    # a reversal inside the loop starts the major branch translated through the reversal point: on
    # it z_A - acos(2 xi - 1)/a_A keeps its value (the shifted-branch form of SMAWire)
    # (the longest stretch of uninterrupted transformation towards austenite: each new reversal
    # starts a branch of its own)
    moving = np.gradient(xi[reheating]) < -1e-4
    edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(int), [0]])))
    first, last = max(zip(edges[::2], edges[1::2]), key=lambda e: e[1] - e[0])
    run = slice(n[1] + (first + last) // 2, n[1] + last)  # its second half: the reversal's samples excluded
    offset = z_A[run] - np.arccos(2 * xi[run] - 1) / (np.pi / (A_f - A_s))
    assert last - first > 10 and np.ptp(offset) < 0.05, (last - first, np.ptp(offset))
    assert offset.mean() < A_s - 5  # well inside the loop: a small temperature change moves xi


# ---------------------------------------------------------------- Eq 17 and several instances

@pytest.mark.parametrize("diameter,expected", [(99e-6, 0.898), (126e-6, 1.143), (63e-6, 0.5715)],
                         ids=["ankle-99um", "knee-126um", "hip-63um"])
def test_step_response_time_constant_is_eq17(diameter, expected):
    # The paper's response times 0.9, 1.14, 0.57 s (ankle, knee, hip) are Eq 17 for these wires:
    # this model gives 0.898, 1.143 and 0.5715 s.
    assert eq17_time_constant(diameter) == pytest.approx(expected, abs=5e-4)
    interface = open_fmu(STANDALONE["2.0"])
    p = parameters_of(interface)
    rise = 40.0  # K: stays below A_s, so xi = 1 and R is constant: a pure first-order response
    area = np.pi * diameter ** 2 / 4
    resistance = p["resistivity_M"] * p["l0"] / area
    volts = np.sqrt(p["h_c"] * np.pi * diameter * p["l0"] * rise * resistance)
    # a reference far beyond the stroke saturates the drive at V_max: a constant voltage
    inst = FmuInstance(interface, "step", ["theta_ref", "theta_ref_ahead"], ["T_out"],
                       dict(d=diameter, K_i=0.0, V_max=volts))
    inst.input_values[:] = [10.0, 10.0]
    inst.reset()
    h, times, temps = 1e-3, [0.0], [p["T_inf"]]
    for k in range(int(5 * expected / h)):
        inst.step(h)
        times.append((k + 1) * h)
        temps.append(inst.outputs()[0])
    target = p["T_inf"] + (1 - np.exp(-1)) * rise
    measured = np.interp(target, temps, times)
    assert measured == pytest.approx(eq17_time_constant(diameter), rel=0.02)
    assert temps[-1] == pytest.approx(p["T_inf"] + rise * (1 - np.exp(-5)), rel=1e-3)


JOINTS = {"ankle": dict(d=99e-6, n=2.0, r_p=0.004), "knee": dict(d=126e-6, n=3.0, r_p=0.006),
          "hip": dict(d=63e-6, n=1.0, r_p=0.003)}


def drive(inst, steps=400):
    out = []
    for k in range(steps):
        inst.input_values[:] = [0.3 * np.sin(2 * np.pi * k * 1e-3), 0.0]
        inst.step(1e-3)
        out.append(inst.outputs().copy())
    return np.array(out)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_instances_with_different_parameters_are_independent(version):
    interface = open_fmu(STANDALONE[version])
    alone = {}
    for joint, params in JOINTS.items():
        inst = FmuInstance(interface, joint, ["theta_ref", "tau_load"], ["theta", "T_out", "V_out"], params)
        inst.reset()
        alone[joint] = drive(inst)
        inst.close()
    together = {j: FmuInstance(interface, j, ["theta_ref", "tau_load"], ["theta", "T_out", "V_out"], p)
                for j, p in JOINTS.items()}
    for inst in together.values():
        inst.reset()
    traces = {j: [] for j in JOINTS}
    for k in range(400):  # interleaved, one step of each in turn
        for joint, inst in together.items():
            inst.input_values[:] = [0.3 * np.sin(2 * np.pi * k * 1e-3), 0.0]
            inst.step(1e-3)
            traces[joint].append(inst.outputs().copy())
    for joint in JOINTS:
        np.testing.assert_array_equal(np.array(traces[joint]), alone[joint])
    # and the parameters did matter
    assert not np.allclose(alone["ankle"], alone["knee"])


# ---------------------------------------------------------------- bad FMUs

def _rezip(source: Path, target: Path, drop: str = "", edit=None) -> Path:
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            if drop and item.filename.startswith(drop):
                continue
            data = zin.read(item.filename)
            if edit and item.filename == "modelDescription.xml":
                data = edit(data)
            zout.writestr(item, data)
    return target


def test_corrupt_zip_names_the_fmu(tmp_path):
    bad = tmp_path / "Broken.fmu"
    bad.write_bytes(STANDALONE["2.0"].read_bytes()[:3000])
    with pytest.raises(FmuError, match=r"Broken\.fmu.*corrupt"):
        open_fmu(bad)
    run = subprocess.run([sys.executable, "-m", "cosim", "fmus", "info", str(bad)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stdout == ""
    assert len(run.stderr.strip().splitlines()) == 1 and "Broken.fmu" in run.stderr


def test_missing_binary_names_the_fmu_and_the_file(tmp_path):
    bad = _rezip(STANDALONE["2.0"], tmp_path / "NoBinary.fmu", drop="binaries/")
    with pytest.raises(FmuError, match=r"NoBinary\.fmu.*binaries/linux64/SMAJointStandalone\.so"):
        open_fmu(bad)


def test_unsupported_fmi_version_is_refused(tmp_path):
    bad = _rezip(STANDALONE["2.0"], tmp_path / "Old.fmu",
                 edit=lambda xml: xml.replace(b'fmiVersion="2.0"', b'fmiVersion="1.0"'))
    with pytest.raises(FmuError, match=r"Old\.fmu: FMI version 1\.0 is not supported"):
        open_fmu(bad)


def test_missing_variable_names_the_fmu_and_the_variable():
    interface = open_fmu(FMUS / "DCMotorJoint.fmu")
    with pytest.raises(FmuError, match=r"DCMotorJoint\.fmu: has no variable 'theta_demand'.*inputs are theta_ref, theta, omega"):
        FmuInstance(interface, "knee_r", ["theta_demand"], ["tau"])
    with pytest.raises(FmuError, match=r"DCMotorJoint\.fmu: has no parameter 'K_q'"):
        FmuInstance(interface, "knee_r", ["theta_ref"], ["tau"], {"K_q": 1.0})
    with pytest.raises(FmuError, match=r"'tau' is an output, not an input"):
        FmuInstance(interface, "knee_r", ["tau"], ["tau"])
    with pytest.raises(FmuError, match=r"DCMotorJoint\.fmu: parameter 'K_p' of instance knee_r: nan is not a number"):
        FmuInstance(interface, "knee_r", ["theta_ref"], ["tau"], {"K_p": float("nan")})  # NaN passes min and max


def test_an_fmu_error_mid_run_carries_the_fmus_message():
    # an absurd drift-correction rate, within its declared range: heating, the wire's state
    # overflows once it transforms (at 0.15 s)
    inst = FmuInstance(open_fmu(STANDALONE["3.0"]), "ankle", ["theta_ref"], ["T_out"], {"k_xi": 1e300})
    inst.reset()
    inst.input_values[0] = 1.0
    with pytest.raises(FmuRunError, match=r"instance ankle.*state T is not finite"):
        for _ in range(1000):
            inst.step(1e-3)


def test_a_long_step_names_the_substep_where_a_state_overflowed():
    # the same overflow reached in 1 ms steps and in one held 1 s step (an importer's warm-up):
    # the FMU names the same substep's time, not the long step's end
    def failure(held: bool) -> str:
        inst = FmuInstance(open_fmu(STANDALONE["3.0"]), "ankle", ["theta_ref"], ["T_out"], {"k_xi": 1e300},
                           max_step=1e-4)
        inst.reset()
        inst.input_values[0] = 1.0
        with pytest.raises(FmuRunError) as err:
            if held:
                inst.step_held(1000, 1e-3, what="the warm-up")  # one step of 1 s
            else:
                for _ in range(1000):
                    inst.step(1e-3)
        inst.close()
        return str(err.value)

    fine, held = failure(False), failure(True)
    when = re.search(r"state T is not finite \(\S+\) at t = (\S+) s", fine).group(1)
    start = re.search(r"the step failed at t = (\S+) s", fine).group(1)
    assert 0 < float(start) < float(when) <= float(start) + 1e-3 + 1e-12, fine
    assert f"at t = {when} s" in held and "the warm-up failed (a step from t = 0 s to 1 s)" in held, held


# ---------------------------------------------------------------- delay(): TransportDelay FMUs

DELAY = {"2.0": FMUS / "TransportDelayStandalone.fmu", "3.0": FMUS / "fmi3" / "TransportDelayStandalone.fmu"}


def _drive_delay(inst, u, h):
    out = []
    for value in u:
        inst.input_values[0] = value
        inst.set_inputs()
        out.append(inst.outputs()[0])
        inst.step(h, push_inputs=False)
    return np.array(out)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("kind", ["cs", "me"])
def test_transport_delay_is_numpy_interpolation_of_the_input_history(version, kind):
    """delay(theta_ref, Eq 17): the output is the input a delay time ago, linear between the
    samples the FMU records (Co-Simulation: every RK4 substep, the input held over the step;
    Model Exchange: every accepted step the importer reports), the start value before."""
    d, h, sub = 126e-6, 0.005, 1e-3
    inst = FmuInstance(open_fmu(DELAY[version]), "delay", ["theta_ref", "tau_load"], ["theta", "time_constant"],
                       {"d": d}, kind=kind, max_step=sub)
    t = np.arange(0, 4.0, h)
    u = 0.4 + 0.3 * np.sin(2 * np.pi * t / 1.5)
    inst.input_values[:] = [u[0], 0.0]
    inst.reset()
    tau = float(inst.outputs()[1])
    assert tau == pytest.approx(eq17_time_constant(d), rel=1e-12)
    out = _drive_delay(inst, u, h)
    inst.close()
    per = int(round(h / sub)) if kind == "cs" else 1
    when = np.concatenate([[0.0], np.arange(1, len(t) * per + 1) * (h / per)])
    what = np.concatenate([[u[0]], np.repeat(u, per)])
    np.testing.assert_allclose(out, np.interp(t - tau, when, what), rtol=0, atol=1e-12)
    assert np.all(out[t < tau] == u[0])  # Modelica: e(t_start) while t - T <= t_start


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_transport_delay_history_is_part_of_the_fmu_state(version, tmp_path):
    """Get, set and serialize the FMU state mid-run: the delay history travels with it, so a
    restored instance continues exactly as the original."""
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    path = DELAY[version]
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = fmpy.extract(str(path), unzipdir=str(tmp_path / "x"))
    cls = FMU2Slave if version == "2.0" else FMU3Slave
    token = md.guid if version == "2.0" else md.instantiationToken
    fmu = cls(guid=token, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="s")
    fmu.instantiate()
    if version == "2.0":
        fmu.setupExperiment(startTime=0.0)
        set_, get = fmu.setReal, fmu.getReal
    else:
        set_, get = fmu.setFloat64, fmu.getFloat64
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h, t = 0.01, 0.0

    def advance(n):
        nonlocal t
        values = []
        for _ in range(n):
            set_([vr["theta_ref"]], [0.3 * math.sin(3 * t)])
            values.append(get([vr["theta"]])[0])
            fmu.doStep(t, h)
            t += h
        return values

    advance(150)
    state = fmu.getFMUState()  # FMPy names these alike for FMI 2 and 3
    blob = fmu.serializeFMUState(state)
    t0 = t
    first = advance(150)
    fmu.setFMUState(fmu.deserializeFMUState(blob))
    t = t0
    again = advance(150)
    assert again == first and np.ptp(first) > 0.1
    fmu.terminate()
    fmu.freeInstance()


def test_libcosim_runs_the_transport_delay():
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=int(1e6))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    override = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=override)
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(DELAY["2.0"]), instance_name="d"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(slave_index=index)}
    override.slave_real_values(index, [refs["theta_ref"]], [0.2])
    assert execution.simulate_until(target_time=int(0.5e9))
    # the input stepped from its start 0 to 0.2 at t = 0; a 0.907 s delay still shows the start
    assert observer.last_real_values(slave_index=index, variable_references=[refs["theta"]]) == [0.0]
    assert execution.simulate_until(target_time=int(1.5e9))
    assert observer.last_real_values(slave_index=index, variable_references=[refs["theta"]]) == pytest.approx([0.2])


# ---------------------------------------------------------------- directional derivatives, dependencies

def _me_instance(path: Path, tmp_path: Path):
    """An FMPy Model Exchange instance of ``path``, initialised, and its modelDescription."""
    import fmpy
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    md = fmpy.read_model_description(str(path))
    folder = fmpy.extract(str(path), unzipdir=str(tmp_path / path.stem / md.fmiVersion))
    fmi3 = md.fmiVersion.startswith("3")
    cls = FMU3Model if fmi3 else FMU2Model
    fmu = cls(guid=md.instantiationToken if fmi3 else md.guid, unzipDirectory=folder,
              modelIdentifier=md.modelExchange.modelIdentifier, instanceName="jac")
    fmu.instantiate()
    if not fmi3:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    return fmu, md, fmi3


@pytest.mark.parametrize("path", ALL_FMUS, ids=lambda p: str(p.relative_to(FMUS)))
def test_directional_derivatives_match_finite_differences_and_the_declared_dependencies(path, tmp_path):
    """fmi2/3GetDirectionalDerivative (CasADi's exact Jacobians) against central differences of
    the outputs and state derivatives, at a state off the start; and every dependency the
    ModelStructure leaves out is one that does not move the unknown."""
    fmu, md, fmi3 = _me_instance(path, tmp_path)
    get = fmu.getFloat64 if fmi3 else fmu.getReal
    set_ = fmu.setFloat64 if fmi3 else fmu.setReal
    nx = len(md.derivatives)
    states = [d.variable.derivative for d in md.derivatives]
    known = [v for v in md.modelVariables if v.causality == "input"] + states
    unknowns = [o.variable for o in md.outputs] + [d.variable for d in md.derivatives]
    rng = np.random.default_rng(1)
    # a point off the start: each known moved a little (inputs, and states such as T, xi, theta)
    point = {v.valueReference: (float(v.start) if v.start is not None else 0.0) + 0.05 * rng.standard_normal()
             for v in known}
    for s in states:
        if s.name == "T":
            point[s.valueReference] = 345.0  # inside the transformation band, where xi moves
        if s.name == "xi":
            point[s.valueReference] = 0.6

    def evaluate(values):
        inputs = [v for v in known if v.causality == "input"]
        if inputs:
            set_([v.valueReference for v in inputs], [values[v.valueReference] for v in inputs])
        if nx:
            x = (ctypes.c_double * nx)(*[values[s.valueReference] for s in states])
            fmu.setContinuousStates(x, nx)
        return np.array(get([u.valueReference for u in unknowns]))

    structure = {u.variable.valueReference: u.dependencies for u in list(md.outputs) + list(md.derivatives)}
    for v in known:
        h = 1e-6 * max(1.0, abs(point[v.valueReference]))
        plus, minus = dict(point), dict(point)
        plus[v.valueReference] += h
        minus[v.valueReference] -= h
        fd = (evaluate(plus) - evaluate(minus)) / (2 * h)
        evaluate(point)
        exact = np.array(fmu.getDirectionalDerivative([u.valueReference for u in unknowns], [v.valueReference], [1.0]))
        np.testing.assert_allclose(exact, fd, rtol=1e-4, atol=1e-6 * (1 + np.abs(fd).max()), err_msg=f"d/d {v.name}")
        for u, value in zip(unknowns, exact):
            declared = structure[u.valueReference]
            if declared is not None and v not in declared:
                assert value == 0.0 and abs(fd[unknowns.index(u)]) < 1e-6, f"{u.name} moves with {v.name}"
    fmu.terminate()
    fmu.freeInstance()


# ---------------------------------------------------------------- the wire's limits

def test_the_drive_never_heats_past_the_temperature_limit_and_the_fmu_warns_if_forced():
    interface = open_fmu(STANDALONE["2.0"])
    p = parameters_of(interface)
    # a drive asked for everything with a voltage that could heat the wire far past the limit and
    # a lead of 1 ms, from cold and from 1 K below the limit (still martensite: heating wanted)
    for start in ({}, {"T": p["T_max"] - 1.0}):
        inst = FmuInstance(interface, "hot", ["theta_ref", "theta_ref_ahead"], ["T_out", "V_out"],
                           {"V_max": 18.0, "tau_lead": 1e-3, **start})
        inst.reset()
        inst.input_values[:] = [10.0, 10.0]
        rows = []
        for _ in range(2000):
            inst.step(1e-3)
            rows.append(inst.outputs().copy())
        temps, volts = np.array(rows).T
        assert temps.max() <= p["T_max"], temps.max()
        assert volts.max() > 10  # the drive did use its voltage
        assert not any("above its declared max" in m for m in inst.log)
        inst.close()
    # started past the limit (nothing the drive did): one warning naming the state and the limit
    inst = FmuInstance(interface, "forced", ["theta_ref"], ["T_out"], {"T": p["T_max"] + 10})
    inst.reset()
    for _ in range(5):
        inst.step(1e-3)
    warnings = [m for m in inst.log if "above its declared max" in m]
    assert len(warnings) == 1 and "state T = 403.15" in warnings[0] and "max 393.15" in warnings[0], list(inst.log)
    inst.close()


@pytest.mark.parametrize("pieces", [(0.01,), (0.003, 0.007), (0.0004, 0.0096)],
                         ids=["10ms", "3+7ms", "0.4+9.6ms"])
def test_the_default_co_simulation_step_is_converged(heat_cool_reference, pieces):
    # the FMU's default internal step (cs_max_step, 0.1 ms) over the heating, reversal and cooling
    # cycle stays within 0.1 % of each variable's range of the converged solution (solve_ivp of
    # the same equations), with fixed or variable communication steps
    settings = dict(K_i=0.0, preview_time=0.0)  # the cycle's drive settings; cs_max_step left at its default
    inst = FmuInstance(open_fmu(STANDALONE["2.0"]), "default", ["theta_ref", "theta_ref_ahead", "tau_load"],
                       ["T_out", "xi_out", "sigma_out", "theta"], settings)
    assert float(inst.interface.variables["cs_max_step"].start) == 1e-4
    inst.reset()
    rows = []
    for theta_ref, duration in HEAT_COOL:
        inst.input_values[:] = [theta_ref, theta_ref, 0.0]
        for _ in range(int(round(duration / OUTPUT_STEP))):
            for h in pieces:
                inst.step(h)
            rows.append(inst.outputs().copy())
    inst.close()
    error = np.max(np.abs(np.array(rows) - heat_cool_reference), axis=0) / np.ptp(heat_cool_reference, axis=0)
    assert np.all(error <= 1e-3), error


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_units_have_base_units_and_dimensionless_variables_say_1(version):
    from xml.etree import ElementTree as ET
    import zipfile

    from cosim.fmubuild.description import base_unit

    root = ET.fromstring(zipfile.ZipFile(STANDALONE[version]).read("modelDescription.xml"))
    units = {u.get("name"): {k: int(v) for k, v in u.find("BaseUnit").attrib.items()} for u in root.iter("Unit")}
    assert units["J/(kg.K)"] == {"m": 2, "s": -2, "K": -1} and units["1"] == {} and units["N.m"] == {"kg": 1, "m": 2, "s": -2}
    for name, exponents in units.items():
        assert exponents == base_unit(name), name
    used = set()
    for v in root.iter("ScalarVariable" if version == "2.0" else "Float64"):
        real = v.find("Real") if version == "2.0" else v
        if real is None:  # cs_substeps, an Integer
            continue
        unit = real.get("unit")
        assert unit in units, v.get("name")  # every Real variable has a defined unit, "1" if dimensionless
        used.add((v.get("name"), unit))
    assert ("xi_out", "1") in used and ("der(T)", "K/s") in used and ("der(xi)", "1/s") in used


def test_the_fmu_carries_its_documentation():
    import zipfile

    page = zipfile.ZipFile(STANDALONE["2.0"]).read("documentation/index.html").decode()
    assert "<h1>SMAActuators.SMAJointStandalone</h1>" in page and "Clausius-Clapeyron" in page  # the annotation
    assert "<td>T_max</td><td>parameter</td><td>K</td>" in page  # this model's variables


def _variables(path: Path) -> dict[str, dict[str, str]]:
    """Every variable of a modelDescription, FMI 2 or 3, as its attributes (the type element's too)."""
    from xml.etree import ElementTree as ET

    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    if root.get("fmiVersion") == "2.0":
        return {v.get("name"): {**v.attrib, **v[0].attrib} for v in root.iter("ScalarVariable")}
    return {v.get("name"): dict(v.attrib) for v in root.find("ModelVariables")}


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_min_and_max_come_from_the_modelica_attributes(version):
    v = _variables(STANDALONE[version])
    assert (v["xi"]["min"], v["xi"]["max"]) == ("0.0", "1.0")  # a state
    assert (v["xi_out"]["min"], v["xi_out"]["max"]) == ("0.0", "1.0")  # an output
    assert (v["epsilon_l"]["min"], v["epsilon_l"]["max"]) == ("0.0", "0.08")  # a parameter
    assert v["n"]["min"] == "1.0" and v["V_out"]["min"] == "0.0" and "max" not in v["V_out"]
    # T <= T_max is a parameter expression: the C layer checks it at run time, the XML cannot say it
    assert v["T"]["min"] == "0.0" and "max" not in v["T"]
    assert "min" not in v["theta"] and "min" not in v["theta_ref"]  # an angle has no physical bound
    for path in ALL_FMUS if version == "2.0" else []:  # every start within its bounds
        for name, a in _variables(path).items():
            if "start" in a:
                assert float(a.get("min", "-inf")) <= float(a["start"]) <= float(a.get("max", "inf")), (path.name, name)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_eq17s_time_constant_is_a_calculated_parameter_read_after_initialisation(version):
    path = fmubuild.fmu_path(FMUS, "FirstOrderLagJoint", version)
    v = _variables(path)["time_constant"]
    assert (v["causality"], v["variability"], v["initial"]) == ("calculatedParameter", "fixed", "calculated")
    from xml.etree import ElementTree as ET

    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    index = {n: str(i + 1) for i, n in enumerate(_variables(path))}
    vr = v["valueReference"]
    if version == "2.0":  # not an output, but an initial unknown
        assert index["time_constant"] not in [u.get("index") for u in root.iter("Unknown") if u in root.find("ModelStructure/Outputs")]
        assert index["time_constant"] in [u.get("index") for u in root.find("ModelStructure/InitialUnknowns")]
    else:
        assert vr not in [o.get("valueReference") for o in root.iter("Output")]
        assert vr in [o.get("valueReference") for o in root.iter("InitialUnknown")]
    inst = FmuInstance(open_fmu(path), "lag", ["theta_ref"], ["tau", "time_constant"], {"d": 126e-6})
    inst.reset()
    tau = float(inst.outputs()[1])
    inst.close()
    assert tau == pytest.approx(eq17_time_constant(126e-6), rel=1e-12)


def test_a_parameter_outside_its_declared_bounds_is_refused_naming_the_fmu_and_the_bound():
    interface = open_fmu(STANDALONE["2.0"])
    with pytest.raises(FmuError, match=r"SMAJointStandalone.fmu: parameter 'n' of instance knee: 0.5 is below its min 1.0"):
        FmuInstance(interface, "knee", ["theta_ref"], ["theta"], {"n": 0.5})
    with pytest.raises(FmuError, match=r"parameter 'epsilon_l' of instance knee: 0.1 is above its max 0.08"):
        FmuInstance(interface, "knee", ["theta_ref"], ["theta"], {"epsilon_l": 0.1})
    FmuInstance(interface, "knee", ["theta_ref"], ["theta"], {"n": 1.0, "epsilon_l": 0.08})  # the bounds themselves


def test_the_drive_never_heats_a_wire_past_its_rated_stress():
    """SMADrive's stress guard: the voltage limit is zero at sigma_max.  A load the wire can hold
    only at 229 MPa: with the guard (sigma_max 172 MPa) the drive stops heating where the stress
    reaches it (the load alone then takes the wire past it); with the rated stress set to 400 MPa
    the same drive heats on past 172 MPa (so the guard, not the load, is what stops it)."""
    interface = open_fmu(STANDALONE["2.0"])
    area = math.pi / 4 * 100e-6 ** 2
    load = 229e6 * area * 0.005  # N.m on the default 100 um wire and 5 mm pulley
    peaks = {}
    for sigma_max in (172e6, 400e6):
        inst = FmuInstance(interface, "loaded", ["theta_ref", "tau_load", "theta_ref_ahead", "tau_ref_ahead"],
                           ["sigma_out", "V_out"], {"sigma_max": sigma_max, "V_max": 8.0})
        inst.input_values[:] = [0.5, 0.0, 0.5, 0.0]
        inst.reset()
        rows = []
        for k in range(3000):
            inst.input_values[1] = inst.input_values[3] = load * min(1.0, k / 1000)  # loaded over 1 s
            inst.step(1e-3)
            rows.append(inst.outputs().copy())
        inst.close()
        sigma, volts = np.array(rows).T
        peaks[sigma_max] = sigma[volts > 0].max()  # the highest stress at which the drive still heated
        if sigma_max == 172e6:
            assert np.all(volts[sigma >= sigma_max] == 0.0)
            assert sigma.max() > sigma_max  # the load itself stretches the wire past it: no drive can stop that
    assert peaks[172e6] < 172e6 < peaks[400e6], {k: v / 1e6 for k, v in peaks.items()}


# ---------------------------------------------------------------- a foreign FMU's interface

def _edited_fmu(tmp_path, name: str, source: Path, edit) -> Path:
    """A copy of ``source`` whose modelDescription.xml is ``edit(text)`` (the binary unchanged)."""
    import zipfile

    with zipfile.ZipFile(source) as z:
        members = {i.filename: z.read(i.filename) for i in z.infolist()}
    members["modelDescription.xml"] = edit(members["modelDescription.xml"].decode()).encode()
    target = tmp_path / name
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for filename, data in members.items():
            z.writestr(filename, data)
    return target


def test_an_unmapped_int8_output_is_ignored_and_the_fmu_runs(tmp_path):
    """An FMI 3.0 FMU with an Int8 output nothing maps: it passes FMPy's validation and the
    mapping's checks, and is not recorded (so the binary is never asked for it)."""
    from cosim.actuation.spec import actuator_specs
    from cosim.scenario import load

    source = ROOT / "fmus" / "fmi3" / "DCMotorJoint.fmu"
    fmu = _edited_fmu(tmp_path, "DCMotorJoint.fmu", source, lambda xml: xml.replace(
        "  </ModelVariables>", '    <Int8 name="Int8_output" valueReference="999" causality="output" '
        'variability="discrete" initial="calculated" />\n  </ModelVariables>').replace(
        "    <InitialUnknown", '    <Output valueReference="999" />\n    <InitialUnknown', 1))
    assert open_fmu(fmu).variables["Int8_output"].type == "Int8"
    assert "Int8_output" not in open_fmu(fmu).recorded()
    scenario = load(ROOT / "scenarios" / "paper_dc.yaml", [f"actuators.knee_r.fmu={fmu}"])
    specs = actuator_specs(scenario["actuators"])
    assert specs["knee_r"].interface.path == fmu


def test_a_mapped_variable_in_degrees_is_refused_naming_it(tmp_path):
    fmu = _edited_fmu(tmp_path, "DegJoint.fmu", ROOT / "fmus" / "DCMotorJoint.fmu",
                      lambda xml: _with_unit(xml, "theta_ref", "deg"))
    run = subprocess.run([sys.executable, "-m", "cosim", "simulate", "scenarios/paper_dc.yaml", "--out",
                          str(tmp_path / "o"), "--set", f"actuators.knee_r.fmu={fmu}"], cwd=ROOT, capture_output=True,
                         text=True)
    assert run.returncode == 2 and not (tmp_path / "o").exists()
    assert run.stderr.strip() == (f"cosim: error: {fmu}: variable 'theta_ref' (actuators.knee_r.variables.theta_ref) "
                                  "is in deg; the joint interface exchanges rad (map a variable in rad, or wrap the FMU)")


def _with_unit(xml: str, name: str, unit: str) -> str:
    """The modelDescription with variable ``name``'s unit set to ``unit`` (FMI 2.0: on its Real
    element; the unit added to the UnitDefinitions so that the file stays valid)."""
    import re

    start = xml.index(f'name="{name}"')
    real = xml.index("<Real", start)
    end = xml.index("/>", real)
    element = re.sub(r' unit="[^"]*"', "", xml[real:end]) + f' unit="{unit}"'
    xml = xml[:real] + element + xml[end:]
    return xml.replace("<UnitDefinitions>", f'<UnitDefinitions>\n    <Unit name="{unit}"/>', 1)
