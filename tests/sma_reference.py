"""The SMA joint's equations written again, independently of the Modelica source and of CasADi,
as numpy right-hand sides for scipy's solve_ivp.  Symbols and equation numbers are the paper's.

Parameters are the FMU's parameter names (read from its modelDescription by the tests), so that a
test can change any of them on both sides at once.
"""

from __future__ import annotations

import numpy as np


def wire_rates(T, xi, V, p):
    """Eq 16 and the Liang-Rogers major loop in rate form; returns dT/dt, dxi/dt, R."""
    area = np.pi * p["d"] ** 2 / 4
    resistivity = xi * p["resistivity_M"] + (1 - xi) * p["resistivity_A"]
    R = resistivity * p["l0"] / area
    mass_heat = p["rho"] * area * p["l0"] * p["c_p"]
    dT = (V ** 2 / R - p["h_c"] * np.pi * p["d"] * p["l0"] * (T - p["T_inf"])) / mass_heat

    def branch(T, start, finish):  # fraction of martensite on a cosine branch from start to finish
        if T <= min(start, finish):
            return 1.0, 0.0
        if T >= max(start, finish):
            return 0.0, 0.0
        a = np.pi / (finish - start)
        return 0.5 * (np.cos(a * (T - start)) + 1), -0.5 * a * np.sin(a * (T - start))

    xi_h, dxi_h = branch(T, p["A_s"], p["A_f"])
    xi_c, dxi_c = branch(T, p["M_f"], p["M_s"])
    if dT > 0 and xi >= xi_h - p["xi_band"]:
        transform = dxi_h * dT
    elif dT < 0 and xi <= xi_c + p["xi_band"]:
        transform = dxi_c * dT
    else:
        transform = 0.0
    target = xi_h if xi > xi_h else (xi_c if xi < xi_c else xi)
    return dT, transform + p["k_xi"] * (target - xi), R


def stress(T, xi, theta, p):
    """Eq 14 (strain from the pulley angle) into Eq 15 integrated from the reference state."""
    strain = -2 * p["r_p"] * (theta - p["theta0"]) / p["l0"] + p["epsilon_l"]
    return (p["sigma0"] + p["D"] * (strain - p["epsilon_l"]) + p["Omega"] * (xi - p["xi0"])
            + p["Theta"] * (T - p["T0"]))


def drive_voltage(theta_ref, theta, e_int, p):
    demand = p["V_hold"] + p["K_p"] * (theta_ref - theta) + p["K_i"] * e_int
    return min(max(demand, 0.0), p["V_max"]), demand


def standalone_rhs(theta_ref, tau_load, p):
    """Eq 12-16 with the PI + feed-forward drive; state (T, xi, e_int, theta, omega)."""

    def rhs(t, x):
        T, xi, e_int, theta, omega = x
        V, demand = drive_voltage(theta_ref, theta, e_int, p)
        dT, dxi, _ = wire_rates(T, xi, V, p)
        sigma = stress(T, xi, theta, p)
        tau_w = np.pi / 4 * p["n"] * p["d"] ** 2 * max(sigma, 0.0) * p["r_p"]  # Eq 13
        tau_s = p["k_s"] * (theta - p["theta0"]) + p["tau_s0"]
        saturated = (demand >= p["V_max"] and theta_ref > theta) or (demand <= 0 and theta_ref < theta)
        de = 0.0 if saturated else theta_ref - theta
        domega = (tau_w - p["c_r"] * omega - tau_load - tau_s) / p["I_e"]  # Eq 12
        return [dT, dxi, de, omega, domega]

    return rhs


def eq17_time_constant(d, rho=6500.0, c_p=837.36, h_c=150.0):
    """Eq 17: tau = rho c_p d / (4 h_c)."""
    return rho * c_p * d / (4 * h_c)
