"""The SMA joint's equations written again, independently of the Modelica source and of CasADi,
as numpy right-hand sides for scipy's solve_ivp.  Symbols and equation numbers are the paper's;
what the paper leaves out (stress-shifted temperatures, minor loops, latent heat, the drive) is
written from its sources as the documentation states them (docs/actuators.md, "The SMA wire"; docs/sma_joints.md).

Parameters are the FMU's parameter names (read from its modelDescription by the tests), so that a
test can change any of them on both sides at once.
"""

from __future__ import annotations

import numpy as np


def _area(p):
    return np.pi * p["d"] ** 2 / 4


def strain(theta, p):
    """Eq 14."""
    return -2 * p["r_p"] * (theta - p["theta0"]) / p["l0"] + p["epsilon_l"]


def stress(T, xi, theta, p):
    """Eq 14 (strain from the pulley angle) into Eq 15 integrated from the reference state."""
    return (p["sigma0"] + p["D"] * (strain(theta, p) - p["epsilon_l"]) + p["Omega"] * (xi - p["xi0"])
            + p["Theta"] * (T - p["T0"]))


def cosine_branch(z, start, finish):
    """A Liang-Rogers cosine branch from ``start`` (xi = 1) to ``finish`` (xi = 0) in the
    stress-shifted temperature z: (xi, d xi/dz).  Heating: A_s..A_f in z = T - sigma/C_A;
    cooling: M_f..M_s in z = T - sigma/C_M."""
    a = np.pi / (finish - start)
    if z <= start:
        return 1.0, 0.0
    if z >= finish:
        return 0.0, 0.0
    return 0.5 * (np.cos(a * (z - start)) + 1), -0.5 * a * np.sin(a * (z - start))


def heating_branch(z, p):
    return cosine_branch(z, p["A_s"], p["A_f"])


def cooling_branch(z, p):
    return cosine_branch(z, p["M_f"], p["M_s"])


def minor_slope(xi, a):
    """d xi/dz inside the loop: the major branch's slope at the same xi (shifted branch)."""
    return -a * np.sqrt(max(xi * (1 - xi), 1e-12))


def stress_at(T, xi, epsilon, p):
    """Eq 15 integrated from the reference state, at the strain ``epsilon``."""
    return (p["sigma0"] + p["D"] * (epsilon - p["epsilon_l"]) + p["Omega"] * (xi - p["xi0"])
            + p["Theta"] * (T - p["T0"]))


def wire_rates(T, xi, V, theta, omega, p):
    """dT/dt and dxi/dt of the bias-spring joint's wire (Eq 14 from the pulley angle)."""
    return wire_rates_at(T, xi, V, strain(theta, p), -2 * p["r_p"] * omega / p["l0"], p)


def wire_rates_at(T, xi, V, epsilon, de, p):
    """dT/dt and dxi/dt of a wire at strain ``epsilon`` straining at ``de``: Eq 16 with the
    latent heat, the stress-shifted kinetics with minor loops, the stress-xi coupling solved as
    the linear equations they are."""
    area = _area(p)
    R = (xi * p["resistivity_M"] + (1 - xi) * p["resistivity_A"]) * p["l0"] / area
    q = (V ** 2 / R - p["h_c"] * np.pi * p["d"] * p["l0"] * (T - p["T_inf"])) / (p["rho"] * area * p["l0"] * p["c_p"])
    sigma = stress_at(T, xi, epsilon, p)
    tension = sigma > 0
    s_pos = sigma if tension else 0.0
    z_A, z_M = T - s_pos / p["C_A"], T - s_pos / p["C_M"]
    xi_h, dxi_h = heating_branch(z_A, p)
    xi_c, dxi_c = cooling_branch(z_M, p)
    a_A, a_M = np.pi / (p["A_f"] - p["A_s"]), np.pi / (p["M_s"] - p["M_f"])

    def rates_for(C, slope):
        # unknowns dT/dt, dxi/dt, dz/dt: dT = q + (L/c_p) dxi; dxi = slope dz;
        # dz = dT - (D de + Omega dxi + Theta dT)/C while in tension (dz = dT if slack)
        k = 1.0 / C if tension else 0.0
        A = np.array([[1.0, -p["L"] / p["c_p"], 0.0],
                      [0.0, 1.0, -slope],
                      [-(1 - k * p["Theta"]), k * p["Omega"], 1.0]])
        b = np.array([q, 0.0, -k * p["D"] * de])
        return np.linalg.solve(A, b)

    k_A = 1.0 / p["C_A"] if tension else 0.0
    k_M = 1.0 / p["C_M"] if tension else 0.0
    if (1 - k_A * p["Theta"]) * q - k_A * p["D"] * de > 0:  # transforming towards austenite
        slope = 0.0 if xi <= 0 else (dxi_h if xi >= xi_h - p["xi_band"] else minor_slope(xi, a_A))
        dT, dxi, _ = rates_for(p["C_A"], slope)
    elif (1 - k_M * p["Theta"]) * q - k_M * p["D"] * de < 0:  # towards martensite
        slope = 0.0 if xi >= 1 else (dxi_c if xi <= xi_c + p["xi_band"] else minor_slope(xi, a_M))
        dT, dxi, _ = rates_for(p["C_M"], slope)
    else:
        dT, dxi = q, 0.0
    target = xi_h if xi > xi_h else (xi_c if xi < xi_c else xi)
    return dT, dxi + p["k_xi"] * (target - xi), R


def drive_voltage(T, xi, theta, e_int, theta_ref, theta_ahead, tau_ahead, p):
    """The bias-spring joint's drive: a target angle, the stress needed there, and the wire's
    inversion (``inversion_voltage``)."""
    area = _area(p)
    sigma = stress(T, xi, theta, p)
    target = theta_ahead + p["K_p"] * (theta_ref - theta) + p["K_i"] * e_int
    need = min(max(sigma, (p["k_s"] * (target - p["theta0"]) + p["tau_s0"] + tau_ahead) / (p["n"] * area * p["r_p"]),
                   p["sigma_taut"]), p["sigma_max"])
    return inversion_voltage(T, xi, strain(theta, p), strain(target, p), need, p)


def inversion_voltage(T, xi, epsilon, epsilon_target, need, p, enable=True):
    """Eq 15 solved for the xi that puts the wire at ``epsilon_target`` under the stress ``need``,
    the branch temperature that reaches it, Eq 16 solved for the power; limited by V_max and the
    temperature and stress guards; 0 if not ``enable``.  (V, the limit)"""
    area = _area(p)
    sigma = stress_at(T, xi, epsilon, p)
    s_pos = max(sigma, 0.0)
    xi_t = p["xi0"] + (need - p["sigma0"] - p["D"] * (epsilon_target - p["epsilon_l"])
                       - p["Theta"] * (T - p["T0"])) / p["Omega"]
    xi_t = min(max(xi_t, 0.0), 1.0)
    a_A, a_M = np.pi / (p["A_f"] - p["A_s"]), np.pi / (p["M_s"] - p["M_f"])
    z_A, z_M = T - s_pos / p["C_A"], T - s_pos / p["C_M"]
    phase = lambda x: np.arccos(min(max(2 * x - 1, -1.0), 1.0))  # noqa: E731  a (z - start) on a branch
    if xi_t <= max(xi, 0.0):
        origin = p["A_s"] if xi >= heating_branch(z_A, p)[0] - p["xi_band"] else z_A - phase(xi) / a_A
        T_t = origin + phase(xi_t) / a_A + max(need, 0.0) / p["C_A"]
    else:
        origin = p["M_f"] if xi <= cooling_branch(z_M, p)[0] + p["xi_band"] else z_M - phase(xi) / a_M
        T_t = origin + phase(xi_t) / a_M + max(need, 0.0) / p["C_M"]
    T_aim = min(T_t, p["T_max"] - p["T_guard"])
    mass = p["rho"] * area * p["l0"]
    power = (p["h_c"] * np.pi * p["d"] * p["l0"] * (T_aim - p["T_inf"])
             + mass * (p["c_p"] * (T_aim - T) + p["L"] * (xi - xi_t)) / p["tau_lead"])
    R = (xi * p["resistivity_M"] + (1 - xi) * p["resistivity_A"]) * p["l0"] / area
    limit = (p["V_max"] * min(max((p["T_max"] - T) / p["T_guard"], 0.0), 1.0)
             * min(max((p["sigma_max"] - sigma) / p["sigma_guard"], 0.0), 1.0))
    V = 0.0 if power <= 0 or not enable else min(np.sqrt(max(power * R, 1e-12)), limit)
    return V, limit


def standalone_rhs(reference, tau_load, p, preview=None):
    """Eq 12-16 with the drive; state (T, xi, e_int, theta, omega).  ``reference(t)`` gives
    theta_ref; the preview inputs are theta_ref(t + preview_time) and tau_load."""
    preview = p["preview_time"] if preview is None else preview

    def rhs(t, x):
        T, xi, e_int, theta, omega = x
        theta_ref = reference(t)
        V, limit = drive_voltage(T, xi, theta, e_int, theta_ref, reference(t + preview), tau_load, p)
        dT, dxi, _ = wire_rates(T, xi, V, theta, omega, p)
        sigma = stress(T, xi, theta, p)
        tau_w = np.pi / 4 * p["n"] * p["d"] ** 2 * max(sigma, 0.0) * p["r_p"]  # Eq 13
        tau_s = p["k_s"] * (theta - p["theta0"]) + p["tau_s0"]
        saturated = (V >= limit and theta_ref > theta) or (V <= 0 and theta_ref < theta)
        de = 0.0 if saturated else theta_ref - theta
        domega = (tau_w - p["c_r"] * omega - tau_load - tau_s) / p["I_e"]  # Eq 12
        return [dT, dxi, de, omega, domega]

    return rhs


def eq17_time_constant(d, rho=6500.0, c_p=837.36, h_c=150.0):
    """Eq 17: tau = rho c_p d / (4 h_c)."""
    return rho * c_p * d / (4 * h_c)


# ---------------------------------------------------------------- the worm-gear joint

def worm_parameters(p, wire):
    """One wire's parameters (``wire_a.d`` -> ``d``) of the worm-gear joint's parameter dict."""
    return {k.split(".", 1)[1]: v for k, v in p.items() if k.startswith(wire + ".")}


def worm_standalone_rhs(reference, tau_load, p, preview=None):
    """The antagonistic pair on a self-locking worm with its drive, the joint under the load
    ``tau_load`` (SMAWormStandalone); state (T_a, T_b, xi_a, xi_b, dphi), as the FMU orders it.
    ``reference(t)`` gives theta_ref; the previews are theta_ref(t + preview_time) and tau_load."""
    preview = p["preview_time"] if preview is None else preview
    a, b = worm_parameters(p, "wire_a"), worm_parameters(p, "wire_b")
    rho = np.arctan(p["mu"])
    eta_f = np.tan(p["lead_angle"]) / np.tan(p["lead_angle"] + rho)
    eta_b = np.tan(p["lead_angle"] - rho) / np.tan(p["lead_angle"])
    lever = lambda w: 2 * w["r_p"] * p["N"] / w["l0"]  # noqa: E731  d epsilon / d phi of a wire
    stiffness = lambda w: np.pi / 4 * w["n"] * w["d"] ** 2 * w["D"] * 2 * w["r_p"] ** 2 / w["l0"]  # noqa: E731
    b_slip = p["t_slip"] * (stiffness(a) + stiffness(b))
    half = min(a["epsilon_l"] - p["epsilon_c"], p["epsilon_c"] - a["sigma_max"] / a["D"]) / lever(a)

    def breakaway(tau):
        fwd = tau / p["N"] * (1 / eta_f if tau > 0 else eta_b)
        bwd = tau / p["N"] * (eta_b if tau > 0 else 1 / eta_f)
        return fwd, bwd

    def pull(w, sigma):
        return np.pi / 4 * w["n"] * w["d"] ** 2 * max(sigma, 0.0) * w["r_p"]  # Eq 13

    def rhs(t, x):
        T_a, T_b, xi_a, xi_b, dphi = x
        phi = p["phi0"] + dphi
        theta = phi - tau_load / p["K_t"]
        eps_a = p["epsilon_c"] - lever(a) * (phi - p["theta0"])
        eps_b = p["epsilon_c"] + lever(b) * (phi - p["theta0"])
        tau_a, tau_b = pull(a, stress_at(T_a, xi_a, eps_a, a)), pull(b, stress_at(T_b, xi_b, eps_b, b))
        fwd, bwd = breakaway(tau_load)
        net = tau_a - tau_b
        rate = (net - fwd if net > fwd else net - bwd if net < bwd else 0.0) / (p["N"] * b_slip)
        # the drive
        ahead_ref = reference(t + preview)
        target = min(max(ahead_ref + tau_load / p["K_t"] + p["K_p"] * (reference(t) - theta), p["theta0"] - half),
                     p["theta0"] + half)
        error = target - phi
        fwd_ahead, bwd_ahead = breakaway(tau_load)
        idle = p["sigma_idle"]
        area = lambda w: np.pi / 4 * w["n"] * w["d"] ** 2 * w["r_p"]  # noqa: E731
        need_a = min(max((max(fwd, fwd_ahead, 0.0) + tau_b) / area(a), idle), a["sigma_max"]) if error > p["band"] else idle
        need_b = min(max((max(-bwd, -bwd_ahead, 0.0) + tau_a) / area(b), idle), b["sigma_max"]) if error < -p["band"] else idle
        V_a, _ = inversion_voltage(T_a, xi_a, eps_a, p["epsilon_c"] - lever(a) * (target - p["theta0"]), need_a, a,
                                   enable=error > p["band"] or idle > 0)
        V_b, _ = inversion_voltage(T_b, xi_b, eps_b, p["epsilon_c"] + lever(b) * (target - p["theta0"]), need_b, b,
                                   enable=error < -p["band"] or idle > 0)
        dT_a, dxi_a, _ = wire_rates_at(T_a, xi_a, V_a, eps_a, -lever(a) * rate, a)
        dT_b, dxi_b, _ = wire_rates_at(T_b, xi_b, V_b, eps_b, lever(b) * rate, b)
        return [dT_a, dT_b, dxi_a, dxi_b, rate]

    return rhs
