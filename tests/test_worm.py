"""The stiff SMA joint: an antagonistic pair of SMA wires on a self-locking worm gear
(SMAActuators.SMAWormJoint and its standalone sibling), against references written here: the
power screw's efficiency, the worm's statics (zero input, a load that cannot back-drive it), the
wire's elastic compliance through the worm, and the same equations written again in numpy
(tests/sma_reference.py) and integrated by solve_ivp."""

from __future__ import annotations

import ctypes
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.actuation.sizing import WORM_RATIOS, eq19_voltage, size_worm_joint, worm_efficiencies, Material
from cosim.fmi.fmu import open_fmu
from cosim.fmi.instance import FmuInstance

sys.path.insert(0, str(Path(__file__).parent))
from sma_reference import worm_standalone_rhs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STANDALONE = ROOT / "fmus" / "SMAWormStandalone.fmu"
JOINT = ROOT / "fmus" / "SMAWormJoint.fmu"
WIRES = ("wire_a", "wire_b")


def pair(d=100e-6, n=8.0, l0=0.5, r_p=0.002, V_max=20.0, lead=0.3, **top) -> dict[str, float]:
    """Start values of a small pair: 8 wires of 100 um, 0.5 m, on a 2 mm drum, ratio 10."""
    start = {"N": 10.0, "theta0": 0.0, "phi0": 0.0, "sigma_idle": 0.0, "preview_time": 0.0, "K_p": 0.0, **top}
    for w in WIRES:
        start.update({f"{w}.d": d, f"{w}.n": n, f"{w}.l0": l0, f"{w}.r_p": r_p, f"{w}.V_max": V_max,
                      f"{w}.tau_lead": lead})
    return start


def run(start: dict, steps, path=STANDALONE, out=0.01,
        outputs=("theta", "T_a", "T_b", "sigma_a", "sigma_b", "power_out")) -> np.ndarray:
    """The standalone joint through ``steps`` of (theta_ref, tau_load, duration), sampled every ``out``."""
    inst = FmuInstance(open_fmu(path), "worm", ["theta_ref", "theta_ref_ahead", "tau_ref_ahead", "tau_load"],
                       list(outputs), start, kind="cs", max_step=start.get("cs_max_step", 1e-4))
    inst.reset()
    rows = []
    try:
        for ref, load, duration in steps:
            inst.input_values[:] = [ref, ref, load, load]
            for _ in range(int(round(duration / out))):
                inst.step(out)
                rows.append(inst.outputs().copy())
    finally:
        inst.close()
    return np.array(rows)


def calculated(path: Path, start: dict, names) -> list[float]:
    inst = FmuInstance(open_fmu(path), "calc", [], list(names), start, kind="cs")
    inst.reset()
    try:
        return [float(v) for v in inst.outputs()]
    finally:
        inst.close()


def assert_within_limits(trace: np.ndarray, start: dict, p: dict) -> None:
    """Every trace of these tests: each wire at most at its temperature limit and its rated stress."""
    T_max = start.get("wire_a.T_max", p["wire_a.T_max"])
    sigma_max = start.get("wire_a.sigma_max", p["wire_a.sigma_max"])
    assert trace[:, 1:3].max() <= T_max, trace[:, 1:3].max()
    assert trace[:, 3:5].max() <= sigma_max, trace[:, 3:5].max()


def parameters(path=STANDALONE) -> dict[str, float]:
    return {n: float(v.start) for n, v in open_fmu(path).variables.items()
            if v.causality == "parameter" and v.start is not None and v.is_real}


def test_the_worm_efficiencies_are_the_power_screw_formulas():
    # Shigley's worm (power screw) without the thread's pressure angle: forward tan(l)/tan(l + rho),
    # back tan(l - rho)/tan(l); at a 5 deg lead and mu 0.1 (rho 5.71 deg): 0.4626 and -0.1418
    lead, mu = math.radians(5.0), 0.1
    rho = math.atan(mu)
    expected = (math.tan(lead) / math.tan(lead + rho), math.tan(lead - rho) / math.tan(lead))
    assert worm_efficiencies(lead, mu) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx((0.4626, -0.1418), abs=1e-4)
    for path in (STANDALONE, JOINT):
        got = calculated(path, {"lead_angle": lead, "mu": mu}, ["eta_forward", "eta_back"])
        assert got == pytest.approx(expected, rel=1e-12)
    # self-locking exactly when the friction angle passes the lead angle
    assert worm_efficiencies(math.radians(5.0), math.tan(math.radians(4.9)))[1] > 0
    assert worm_efficiencies(math.radians(5.0), math.tan(math.radians(5.1)))[1] < 0


@pytest.mark.parametrize("load", [-0.3, 0.3])
def test_a_self_locking_worm_holds_any_load_with_no_power(load):
    # zero input: on target, both wires cold and unpowered; a load of either sign cannot turn the
    # worm, so the joint sits at its gear angle less the deflection of K_t, exactly, at no power
    start = pair(phi0=0.1, theta0=0.0)
    stiffness = parameters()["K_t"]
    trace = run(start, [(0.1 - load / stiffness, load, 3.0)])  # the reference: the deflected pose
    theta, power = trace[:, 0], trace[:, 5]
    np.testing.assert_allclose(theta, 0.1 - load / stiffness, atol=1e-12)
    assert power.max() == 0.0
    assert_within_limits(trace, start, parameters())


def test_a_worm_that_is_not_self_locking_is_back_driven_by_the_load():
    # the same, with little friction (rho 1.1 deg < the 5 deg lead): the load turns the gear its way
    # until the cold wire on that side comes taut and holds it (Eq 15's elastic stop at its prestrain)
    start = pair(phi0=0.0, mu=0.02, band=1.0)  # band: the drive stays out of it
    trace = run(start, [(0.0, 0.3, 1.0)])
    theta = trace[:, 0]
    assert theta[-1] < -0.1  # a positive load resists positive turns: it pushes the joint negative
    assert abs(theta[-1] - theta[-20]) < 1e-6  # and stops there


def test_unloading_a_pulling_wire_springs_the_joint_by_its_elastic_compliance_through_the_worm():
    # the worm blocks the load from pushing back, but not a stretched wire from pulling.  Cold
    # wire_a, stretched past its prestrain at the stroke's end, pulls elastically (Eq 15 at xi = 1);
    # the load's breakaway torque tau/(N eta_forward) holds the worm; when the load drops below
    # what the wire pulls, the wire contracts until its torque is the new breakaway: the gear turns
    # by (tau_a - tau_new/(N eta_forward)) / (N k), k = 2 A D r_p^2 / l0 the wire's stiffness on
    # the drum (Eq 13-15)
    start = pair(phi0=-0.25, band=1.0)  # band 1 rad: no drive, the wires cold as they are
    p = parameters()
    eta_f, _ = worm_efficiencies(p["lead_angle"], p["mu"])
    area = math.pi / 4 * start["wire_a.n"] * start["wire_a.d"] ** 2
    lever = 2 * start["wire_a.r_p"] * start["N"] / start["wire_a.l0"]
    strain = p["epsilon_c"] + lever * 0.25
    assert strain > p["wire_a.epsilon_l"]  # taut
    tau_a = area * p["wire_a.D"] * (strain - p["wire_a.epsilon_l"]) * start["wire_a.r_p"]
    held, dropped = 1.2 * tau_a * 10 * eta_f, 0.4 * tau_a * 10 * eta_f  # breakaway 1.2 and 0.4 tau_a
    trace = run(start, [(-0.25, held, 0.5), (-0.25, dropped, 0.5)], outputs=("theta", "sigma_a"))
    gear = trace[:, 0] + np.where(np.arange(len(trace)) < 50, held, dropped) / p["K_t"]  # theta + tau / K_t
    np.testing.assert_allclose(gear[:50], -0.25, atol=1e-12)  # held: the wire pulls less than the breakaway
    k = 2 * area * p["wire_a.D"] * start["wire_a.r_p"] ** 2 / start["wire_a.l0"]
    assert gear[-1] - (-0.25) == pytest.approx((tau_a - dropped / (10 * eta_f)) / (10 * k), rel=1e-6)
    assert trace[-1, 1] * area * start["wire_a.r_p"] == pytest.approx(dropped / (10 * eta_f), rel=1e-6)


STEPS = [(0.0, 0.05, 1.0), (0.15, 0.05, 4.0), (0.15, 0.05, 2.0), (-0.15, 0.05, 5.0), (-0.15, 0.05, 2.0)]


@pytest.fixture(scope="module")
def worm_reference():
    p = parameters()
    start = pair()
    p.update(start)
    declared = open_fmu(STANDALONE).variables  # the states' start values
    x = [float(declared[n].start) for n in ("wire_a.T", "wire_b.T", "wire_a.xi", "wire_b.xi", "dphi")]
    rows = []
    for ref, load, duration in STEPS:
        times = np.arange(1, int(round(duration / 0.01)) + 1) * 0.01
        sol = solve_ivp(worm_standalone_rhs(lambda t, r=ref: r, load, p), (0, duration), x, method="DOP853",
                        rtol=1e-10, atol=1e-10, t_eval=times, max_step=1e-3)
        assert sol.success
        for T_a, T_b, _, _, dphi in sol.y.T:
            rows.append([p["phi0"] + dphi - load / p["K_t"], T_a, T_b])
        x = sol.y[:, -1]
    return np.array(rows)


def test_the_worm_joint_matches_solve_ivp_over_a_move_a_hold_and_a_reversal(worm_reference):
    # the drive moves the joint against a load, holds it (its wire cooling, the worm holding),
    # and reverses it: the FMU (RK4) against solve_ivp (DOP853, 1e-10) of tests/sma_reference.py.
    # The gates (a wire powered only off target) and the worm's stick-slip switch are
    # discontinuities that neither integrator locates, so both converge at first order there
    # (about 1e-3 of the range at a 1 ms substep, 1e-4 at 0.1 ms)
    span = np.ptp(worm_reference, axis=0)
    errors = {}
    for h in (1e-3, 1e-4):
        start = pair(cs_max_step=h)
        trace = run(start, STEPS, outputs=("theta", "T_a", "T_b", "sigma_a", "sigma_b", "power_out"))
        assert_within_limits(trace, start, parameters())
        errors[h] = (np.abs(trace[:, :3] - worm_reference).max(axis=0) / span).max()
    assert errors[1e-4] < 2e-4, errors
    assert errors[1e-4] < errors[1e-3] / 10, errors  # a refined step converges
    # the walk it took: to the target within the band, held, reversed
    assert worm_reference[600, 0] == pytest.approx(0.15 - 0.0005, abs=0.0025)
    assert worm_reference[-1, 0] == pytest.approx(-0.15 - 0.0005, abs=0.0025)


def test_the_worm_fmus_equations_match_solve_ivp_to_1e6_of_the_range(worm_reference):
    # the FMU's own equations, integrated as accurately as the reference: its Model Exchange
    # interface (fmpy's FMU2Model, its derivatives and outputs) under solve_ivp (DOP853, 1e-10),
    # against tests/sma_reference.py's equations under the same.  This separates the equations
    # from the integrator: the RK4 of the Co-Simulation interface converges at first order through
    # the gates and the stick-slip switch (the test above), this one agrees to the tolerance
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model

    md = read_model_description(str(STANDALONE))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(STANDALONE))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="worm-me")
    inputs = [refs[n] for n in ("theta_ref", "theta_ref_ahead", "tau_ref_ahead", "tau_load")]
    outputs = [refs[n] for n in ("theta", "T_a", "T_b", "sigma_a", "sigma_b")]
    states = len(md.derivatives)
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        start = pair()
        fmu.setReal([refs[n] for n in start], list(start.values()))
        fmu.enterInitializationMode()
        fmu.setReal(inputs, [STEPS[0][0], STEPS[0][0], STEPS[0][1], STEPS[0][1]])
        fmu.exitInitializationMode()
        fmu.newDiscreteStates()
        fmu.enterContinuousTimeMode()
        buf = (ctypes.c_double * states)()
        fmu.getContinuousStates(buf, states)
        x = np.array(buf[:])

        def at(t, state):
            fmu.setTime(t)
            fmu.setContinuousStates((ctypes.c_double * states)(*state), states)

        def rhs(t, state):
            at(t, state)
            dx = (ctypes.c_double * states)()
            fmu.getDerivatives(dx, states)
            return np.array(dx[:])

        rows, clock = [], 0.0
        for ref, load, duration in STEPS:
            fmu.setReal(inputs, [ref, ref, load, load])
            times = clock + np.arange(1, int(round(duration / 0.01)) + 1) * 0.01
            sol = solve_ivp(rhs, (clock, clock + duration), x, method="DOP853", rtol=1e-10, atol=1e-10,
                            t_eval=times, max_step=1e-3)
            assert sol.success
            for t, state in zip(sol.t, sol.y.T):
                at(t, state)
                rows.append(fmu.getReal(outputs))
            x, clock = sol.y[:, -1], clock + duration
    finally:
        fmu.terminate()
        fmu.freeInstance()
    trace = np.array(rows)
    assert_within_limits(trace, pair(), parameters())
    error = (np.abs(trace[:, :3] - worm_reference).max(axis=0) / np.ptp(worm_reference, axis=0)).max()
    assert error < 1e-6, error


def test_the_worm_sizing_carries_the_torque_through_the_worm_and_covers_the_range():
    material = Material.default()
    t = np.linspace(0, 10, 1001)
    torque = 0.3 * np.sin(2 * np.pi * t / 10) + 0.1
    angle = 0.8 + 0.4 * np.sin(2 * np.pi * t / 10)
    s = size_worm_joint("knee_r", torque, angle, design={"lead_angle": math.radians(5), "mu": 0.1},
                        max_stress=172e6, pulley_radius=0.002, diameters=[50e-6, 76e-6, 100e-6, 150e-6],
                        max_wires=100, max_voltage=60.0, overdrive=2.0, material=material)
    eta_f, eta_b = worm_efficiencies(math.radians(5), 0.1)
    # Eq 18 through the worm: one bundle alone carries the largest breakaway torque at sigma_max
    breakaway = max(0.4 / (s.ratio * eta_f), 0.2 * -eta_b / s.ratio)
    assert s.wire_torque == pytest.approx(breakaway, rel=1e-3)
    assert s.wires * math.pi / 4 * s.diameter ** 2 * 172e6 * 0.002 >= breakaway
    assert s.ratio in WORM_RATIOS
    # the drive's headroom within the voltage, and nothing thinner would do
    assert 2.0 * eq19_voltage(s.diameter, s.length, material, 172e6) <= 60.0
    assert all(2.0 * eq19_voltage(d, s.length * r / s.ratio, material, 172e6) > 60.0
               for d in (50e-6, 76e-6, 100e-6) if d < s.diameter for r in WORM_RATIOS)
    # the FMU's own stroke (its phi_range, from the sized parameters) covers the pattern's range
    start = {k: v for k, v in s.fmu_parameters(material).items()}
    (half,) = calculated(JOINT, start, ["phi_range"])
    assert half == pytest.approx(0.5 * s.angle_range, rel=1e-9)
    assert s.theta0 - half <= angle.min() and angle.max() <= s.theta0 + half
    assert start["phi0"] == angle[0]


def test_the_sma_walker_scenario_sizes_a_worm_joint_for_every_joint():
    # the scenario's sizing dispatches on the FMU (wire components: the worm's sizing) and its
    # parameters reach both bundles; each FMU's own stroke covers its joint's pattern
    from cosim.master.runs import sized_actuators
    from cosim.model.setup import requested_pattern
    from cosim.scenario import load

    s, pattern, _, _ = requested_pattern(load(ROOT / "scenarios" / "sma_walker.yaml",
                                              ["gait.cycle_time=4", "gait.cycles=1"]))
    sized = sized_actuators(s, pattern)
    material = Material.default()
    for joint, spec in sized.specs.items():
        params = sized.parameters[joint]
        assert params["wire_a.d"] == params["wire_b.d"] and params["wire_a.n"] == params["wire_b.n"]
        assert params["wire_a.sigma_max"] == s.scenario["actuation"]["max_stress"]
        (half,) = calculated(spec.fmu, spec.real_parameters(params, spec.interface), ["phi_range"])
        angle = pattern.columns[joint]
        assert params["theta0"] - half <= angle.min() and angle.max() <= params["theta0"] + half
        assert 2.0 * eq19_voltage(params["wire_a.d"], params["wire_a.l0"], material,
                                  s.scenario["actuation"]["max_stress"]) <= s.scenario["actuation"]["max_voltage"]
