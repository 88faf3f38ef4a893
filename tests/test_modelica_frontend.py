"""The Modelica sources flatten (pymoca) into explicit ODEs that match the paper's equations,
written again here independently of the Modelica text."""

from pathlib import Path

import numpy as np
import pytest
from sma_reference import drive_voltage, stress, wire_rates

from cosim.fmubuild.frontend import ModelError, load_model

MODELICA = Path(__file__).resolve().parents[1] / "modelica"
PI = np.pi


@pytest.fixture(scope="module")
def standalone():
    return load_model(MODELICA, "SMAActuators.SMAJointStandalone")


def params(model, **overrides):
    p = {v.name: v.start for v in model.parameters}
    p.update(overrides)
    return p


def reference_rates(p, T, xi, theta, omega, e_int, theta_ref, tau_load, theta_ahead, tau_ahead):
    """Eq 12-16 with the stress-shifted kinetics, minor loops, latent heat and the drive, as
    tests/sma_reference.py writes them from the documentation."""
    V, _ = drive_voltage(T, xi, theta, e_int, theta_ref, theta_ahead, tau_ahead, p)
    T_rate, xi_rate, _ = wire_rates(T, xi, V, theta, omega, p)
    area = PI * p["d"] ** 2 / 4
    sigma = stress(T, xi, theta, p)
    tau_w = p["n"] * area * max(sigma, 0.0) * p["r_p"]
    domega = (tau_w - p["c_r"] * omega - tau_load - (p["k_s"] * (theta - p["theta0"]) + p["tau_s0"])) / p["I_e"]
    return T_rate, xi_rate, omega, domega


def inputs_of(model, **values):
    return [values[u.name] for u in model.inputs]


def state_vector(model, **values):
    return [values[s.name] for s in model.states]


def rates(model, p, inputs, **state):
    """der(x) of the flattened model, by state name."""
    xdot = np.array(model.ode(state_vector(model, **state), inputs, list(p.values()), [])).ravel()
    return dict(zip((s.name for s in model.states), xdot))


def test_standalone_joint_rates_match_the_equations(standalone):
    m = standalone
    rng = np.random.default_rng(3)
    assert sorted(s.name for s in m.states) == ["T", "e_int", "omega", "theta", "xi"]
    for _ in range(20):
        p = params(m, l0=rng.uniform(0.05, 0.2), d=rng.uniform(50e-6, 150e-6), V_max=rng.uniform(1, 5))
        state = dict(T=rng.uniform(293, 360), xi=rng.uniform(0, 1), theta=rng.uniform(-0.3, 0.3),
                     omega=rng.uniform(-1, 1), e_int=rng.uniform(-0.01, 0.01))
        u = dict(theta_ref=rng.uniform(-0.3, 0.3), tau_load=rng.uniform(-0.05, 0.05),
                 theta_ref_ahead=rng.uniform(-0.3, 0.3), tau_ref_ahead=rng.uniform(-0.05, 0.05))
        got = rates(m, p, inputs_of(m, **u), **state)
        T_rate, xi_rate, dtheta, domega = reference_rates(p, state["T"], state["xi"], state["theta"], state["omega"],
                                                          state["e_int"], u["theta_ref"], u["tau_load"],
                                                          u["theta_ref_ahead"], u["tau_ref_ahead"])
        assert got["T"] == pytest.approx(T_rate, rel=1e-9)
        assert got["xi"] == pytest.approx(xi_rate, rel=1e-9, abs=1e-12)
        assert got["theta"] == pytest.approx(dtheta, rel=1e-12)
        assert got["omega"] == pytest.approx(domega, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("d_um,tau_paper", [(99, 0.9), (126, 1.14), (63, 0.57)])
def test_cooling_time_constant_is_eq17(standalone, d_um, tau_paper):
    """Unpowered, the wire relaxes to T_inf with tau = rho c_p d / (4 h_c) (Eq 17); the response
    times implied by the paper correspond to these diameters under the appendix's data."""
    m = standalone
    p = params(m, d=d_um * 1e-6, V_max=0.0)
    eps = 1e-3
    u = inputs_of(m, theta_ref=0.0, tau_load=0.0, theta_ref_ahead=0.0, tau_ref_ahead=0.0)
    slope = rates(m, p, u, T=p["T_inf"] + eps, xi=1.0, theta=0.0, omega=0.0, e_int=0.0)["T"] / eps
    tau = -1 / slope
    assert tau == pytest.approx(6500 * 837.36 * d_um * 1e-6 / (4 * 150), rel=1e-9)
    assert tau == pytest.approx(tau_paper, rel=0.01)


def test_hysteresis_major_branch_and_minor_loop_slopes(standalone):
    m = standalone
    p = params(m, L=0.0)  # no latent heat: dxi/dt is the branch slope times dT/dt
    slack = 1.0  # rad past theta0: the wire is slack, so no stress shifts its temperatures
    heat = inputs_of(m, theta_ref=5.0, theta_ref_ahead=5.0, tau_load=0.0, tau_ref_ahead=0.0)
    cool = inputs_of(m, theta_ref=-5.0, theta_ref_ahead=-5.0, tau_load=0.0, tau_ref_ahead=0.0)
    # on the major heating branch, halfway between A_s = 341.15 and A_f = 351.15: the cosine's slope
    r = rates(m, p, heat, T=346.15, xi=0.5, theta=slack, omega=0.0, e_int=0.0)
    assert r["T"] > 0 and r["xi"] < 0
    assert r["xi"] == pytest.approx(-0.5 * PI / 10 * np.sin(PI * 0.5) * r["T"], rel=1e-9)
    # inside the loop (330 K, between the branches) cooling transforms at once (a minor loop), at
    # the slope the major cooling branch has at the same xi, -a_M sqrt(xi (1 - xi))
    r = rates(m, p, cool, T=330.0, xi=0.5, theta=slack, omega=0.0, e_int=0.0)
    assert r["T"] < 0 and r["xi"] > 0
    assert r["xi"] == pytest.approx(-PI / 10 * 0.5 * r["T"], rel=1e-9)
    # fully martensite below A_s: heating does not transform
    r = rates(m, p, heat, T=330.0, xi=1.0, theta=slack, omega=0.0, e_int=0.0)
    assert r["T"] > 0 and r["xi"] == 0.0


def test_latent_heat_slows_the_transformation_and_vanishes_at_zero(standalone):
    m = standalone
    heat = inputs_of(m, theta_ref=5.0, theta_ref_ahead=5.0, tau_load=0.0, tau_ref_ahead=0.0)
    state = dict(T=346.15, xi=0.5, theta=1.0, omega=0.0, e_int=0.0)  # slack wire on the heating branch
    # a low V_max: the drive saturates with or without the latent heat, so both see the same voltage
    with_l, without = rates(m, params(m, V_max=2.0), heat, **state), rates(m, params(m, L=0.0, V_max=2.0), heat, **state)
    p = params(m)
    slope = -0.5 * PI / 10  # d xi / dT on the branch at its middle
    # dT/dt = q + (L/c_p) dxi/dt and dxi/dt = slope dT/dt: dT/dt = q / (1 - L slope / c_p)
    assert with_l["T"] == pytest.approx(without["T"] / (1 - p["L"] / p["c_p"] * slope), rel=1e-9)
    assert 0 < with_l["T"] < 0.5 * without["T"]  # heating, slowed: 24 kJ/kg against the 10 K band's ~8 kJ/kg of sensible heat
    # outside the transformation (below A_s) the latent heat changes nothing: Eq 17 holds there
    cold = dict(state, T=320.0, xi=1.0)
    assert rates(m, params(m, V_max=2.0), heat, **cold)["T"] == pytest.approx(
        rates(m, params(m, L=0.0, V_max=2.0), heat, **cold)["T"], rel=1e-12)


def test_every_actuator_shares_the_joint_interface():
    for name in ("SMAJointActuator", "FirstOrderLagJoint", "DCMotorJoint"):
        m = load_model(MODELICA, f"SMAActuators.{name}")
        assert [v.name for v in m.inputs][:3] == ["theta_ref", "theta", "omega"]
        assert m.outputs[0].name == "tau"


def test_dc_motor_torque_limit():
    m = load_model(MODELICA, "SMAActuators.DCMotorJoint")
    p = {v.name: v.start for v in m.parameters}
    y = np.array(m.out([], [1.0, 0.0, 0.0], list(p.values()), [])).ravel()
    assert y[0] == pytest.approx(p["tau_max"])
    y = np.array(m.out([], [0.01, 0.0, 0.2], list(p.values()), [])).ravel()
    assert y[0] == pytest.approx(p["K_p"] * 0.01 - p["K_d"] * 0.2)


def test_algebraic_loop_and_nonaffine_are_clear_errors(tmp_path):
    (tmp_path / "Bad.mo").write_text(
        "package Bad\n model Loop\n input Real u; output Real y; Real z;\n equation\n"
        " y = z + u;\n z = y - 2*u;\n end Loop;\n"
        " model Cubic\n input Real u; output Real y;\n equation\n y^3 = u;\n end Cubic;\nend Bad;\n")
    with pytest.raises(ModelError, match=r"Bad.Loop: algebraic loop among equations \[1, 2\] in y, z"):
        load_model(tmp_path, "Bad.Loop")
    with pytest.raises(ModelError, match="Bad.Cubic: equation 1 is not affine in y"):
        load_model(tmp_path, "Bad.Cubic")
    with pytest.raises(ModelError, match="Bad.Missing"):
        load_model(tmp_path, "Bad.Missing")
