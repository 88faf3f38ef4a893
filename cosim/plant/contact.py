"""The paper's ground contact (Eq 7-11) as pure functions over numpy arrays.

Each foot's sole is divided into ``segments`` points from heel to toe; every point that sinks
below the floor carries a compliant normal force and an elasto-plastic friction force, and the
forces of a foot are summed by applying them at their points.

* Eq 11, normal force: N = K·δ + c·δ̇ for a penetration δ > 0 (δ̇ its rate), never pulling
  (N >= 0), zero above the floor.  K and c are per point (the foot's total over its points).
* Eq 7, friction: F = −N·(σ0·z + σ1·ż) − σ2·v, the elasto-plastic model of Dupont et al. with
  the bristle deflection z as state; scaling the bristle terms by N makes the friction
  coefficient, not the force, the material property (as for Coulomb friction).
* Eq 8, the state: ż = v·(1 − α(z, v)·z/z_ss(v)), with z_ss = f_ss(v)/σ0 sign(v).
* Eq 9, steady-state (Stribeck) friction coefficient: f_ss(v) = μ_c + (μ_s − μ_c)·exp(−(v/v_s)²).
* Eq 10, the mixing function α: 0 while |z| <= z_ba (pure stiction: the bristle behaves as a
  spring, so a force below breakaway gives no drift); a smooth sine ramp up to 1 between z_ba
  and z_max = z_ss; 1 beyond; and 0 whenever z and v have opposite signs (unloading is elastic).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactParameters:
    """Defaults sized for the 1 kg paper robot at a 1 ms physics step (documented in docs/cosimulation.md)."""

    stiffness: float = 1.0e5       # K, N/m for the whole foot (1 kg settles 0.1 mm)
    damping: float = 300.0         # c, N.s/m for the whole foot
    mu_static: float = 0.9         # μ_s
    mu_coulomb: float = 0.7        # μ_c
    stribeck_velocity: float = 0.01  # v_s, m/s
    sigma0: float = 2.0e3          # σ0, 1/m: bristle stiffness per newton of normal force
    sigma1: float = 20.0           # σ1, s/m: bristle damping per newton of normal force
    sigma2: float = 0.05           # σ2, N.s/m: viscous friction
    breakaway_fraction: float = 0.7  # z_ba / z_max
    segments: int = 8              # points along each sole

    def scaled_to(self, mass: float) -> "ContactParameters":
        """The same contact for a robot of ``mass`` kg: stiffness and damping in proportion."""
        k = mass / 1.0
        return ContactParameters(**{**self.__dict__, "stiffness": self.stiffness * k, "damping": self.damping * k})


def normal_force(depth: np.ndarray, depth_rate: np.ndarray, stiffness: float, damping: float) -> np.ndarray:
    """Eq 11 per point: K δ + c δ̇ where δ > 0, clipped at 0 (the floor only pushes)."""
    return np.where(depth > 0, np.maximum(stiffness * depth + damping * depth_rate, 0.0), 0.0)


def steady_state_friction(v: np.ndarray, p: ContactParameters) -> np.ndarray:
    """Eq 9: the Stribeck curve f_ss(v), a friction coefficient."""
    return p.mu_coulomb + (p.mu_static - p.mu_coulomb) * np.exp(-(np.asarray(v) / p.stribeck_velocity) ** 2)


def mixing(z: np.ndarray, v: np.ndarray, p: ContactParameters) -> np.ndarray:
    """Eq 10: α(z, v) in [0, 1]."""
    z_max = steady_state_friction(v, p) / p.sigma0
    z_ba = p.breakaway_fraction * z_max
    a = np.abs(z)
    ramp = 0.5 * np.sin(np.pi * (a - 0.5 * (z_max + z_ba)) / (z_max - z_ba)) + 0.5
    alpha = np.where(a <= z_ba, 0.0, np.where(a >= z_max, 1.0, ramp))
    return np.where(np.sign(z) == np.sign(v), alpha, 0.0)


def bristle_rate(z: np.ndarray, v: np.ndarray, p: ContactParameters) -> np.ndarray:
    """Eq 8: ż = v (1 − α z / z_ss)."""
    z_ss = steady_state_friction(v, p) / p.sigma0
    return v * (1.0 - mixing(z, v, p) * np.abs(z) / z_ss)


def friction_force(N: np.ndarray, z: np.ndarray, zdot: np.ndarray, v: np.ndarray, p: ContactParameters) -> np.ndarray:
    """Eq 7: the tangential force on the foot, opposing the sliding velocity v."""
    return -N * (p.sigma0 * z + p.sigma1 * zdot) - p.sigma2 * v


def advance_bristles(z: np.ndarray, v: np.ndarray, dt: float, p: ContactParameters, substeps: int = 10):
    """Integrate Eq 8 over dt with v held (explicit substeps; the bristle is the fastest state).

    Returns the new z and its mean rate over the step (for Eq 7's σ1 term)."""
    z0 = z.copy()
    h = dt / substeps
    for _ in range(substeps):
        z = z + h * bristle_rate(z, v, p)
    return z, (z - z0) / dt
