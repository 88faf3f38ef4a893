"""The Modelica sources flatten (pymoca) into explicit ODEs that match the paper's equations,
written again here independently of the Modelica text."""

from pathlib import Path

import numpy as np
import pytest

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


def reference_rates(p, T, xi, theta, omega, e_int, theta_ref, tau_load):
    """Eq 12-16 and the drive law, from the paper and the model's documentation."""
    area = PI * p["d"] ** 2 / 4
    R = (xi * p["resistivity_M"] + (1 - xi) * p["resistivity_A"]) * p["l0"] / area
    v_demand = p["V_hold"] + p["K_p"] * (theta_ref - theta) + p["K_i"] * e_int
    V = min(max(v_demand, 0.0), p["V_max"])
    mass = p["rho"] * area * p["l0"]
    T_rate = (V**2 / R - p["h_c"] * PI * p["d"] * p["l0"] * (T - p["T_inf"])) / (mass * p["c_p"])
    eps = -2 * p["r_p"] * (theta - p["theta0"]) / p["l0"] + p["epsilon_l"]
    sigma = p["sigma0"] + p["D"] * (eps - p["epsilon_l"]) + p["Omega"] * (xi - p["xi0"]) + p["Theta"] * (T - p["T0"])
    tau_w = 0.25 * PI * p["n"] * p["d"] ** 2 * max(sigma, 0.0) * p["r_p"]
    domega = (tau_w - p["c_r"] * omega - tau_load - (p["k_s"] * (theta - p["theta0"]) + p["tau_s0"])) / p["I_e"]
    return T_rate, omega, domega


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
        theta_ref, tau_load = rng.uniform(-0.3, 0.3), rng.uniform(-0.05, 0.05)
        got = rates(m, p, [theta_ref, tau_load], **state)
        T_rate, dtheta, domega = reference_rates(p, state["T"], state["xi"], state["theta"], state["omega"],
                                                 state["e_int"], theta_ref, tau_load)
        assert got["T"] == pytest.approx(T_rate, rel=1e-12)
        assert got["theta"] == pytest.approx(dtheta, rel=1e-12)
        assert got["omega"] == pytest.approx(domega, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("d_um,tau_paper", [(99, 0.9), (126, 1.14), (63, 0.57)])
def test_cooling_time_constant_is_eq17(standalone, d_um, tau_paper):
    """Unpowered, the wire relaxes to T_inf with tau = rho c_p d / (4 h_c) (Eq 17); the response
    times implied by the paper correspond to these diameters under the appendix's data."""
    m = standalone
    p = params(m, d=d_um * 1e-6, V_max=0.0)
    eps = 1e-3
    slope = rates(m, p, [0.0, 0.0], T=p["T_inf"] + eps, xi=1.0, theta=0.0, omega=0.0, e_int=0.0)["T"] / eps
    tau = -1 / slope
    assert tau == pytest.approx(6500 * 837.36 * d_um * 1e-6 / (4 * 150), rel=1e-9)
    assert tau == pytest.approx(tau_paper, rel=0.01)


def test_hysteresis_branches_hold_xi_between_them(standalone):
    m = standalone
    p = params(m)
    # heating through the A_s..A_f band on the heating branch: xi follows the cosine
    T = 346.15  # halfway between A_s = 341.15 and A_f = 351.15
    xi_branch = 0.5 * (np.cos(PI * 0.5) + 1)
    # heating: a big angle error drives V_max
    r = rates(m, p, [1.0, 0.0], T=T, xi=xi_branch, theta=0.0, omega=0.0, e_int=0.0)
    assert r["T"] > 0 and r["xi"] < 0
    assert r["xi"] == pytest.approx(-0.5 * PI / 10 * np.sin(PI * 0.5) * r["T"], rel=1e-9)
    # inside the loop (no branch reached), cooling does not transform
    r = rates(m, p, [-1.0, 0.0], T=330.0, xi=0.5, theta=0.0, omega=0.0, e_int=0.0)
    assert r["T"] < 0 and r["xi"] == 0.0


def test_every_actuator_shares_the_joint_interface():
    for name in ("SMAJointActuator", "FirstOrderLagJoint", "DCMotorJoint"):
        m = load_model(MODELICA, f"SMAActuators.{name}")
        assert [v.name for v in m.inputs] == ["theta_ref", "theta", "omega"]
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
