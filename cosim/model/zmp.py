"""Zero Moment Point (the paper's Eq 6) and the stability margin.

For planar segments i with mass m_i, CoM (x_i, y_i) and moment of inertia I_i about the CoM,
turning at theta_i (counter-clockwise, x forward, y up):

    x_zmp = [sum m_i (ydd_i + g) x_i - sum m_i xdd_i y_i + sum I_i thetadd_i] / sum m_i (ydd_i + g)

This follows from the moment balance about each CoM with the floor's reaction at (x_zmp, 0);
the inertia term's sign is + because theta is counter-clockwise here (the paper's figure uses
the opposite sense of rotation, hence its minus sign).  For one point mass it reduces to
x - y xdd / (ydd + g).
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81  # m/s^2


def second_derivative(values: np.ndarray, dt: float) -> np.ndarray:
    """Second time derivative of uniformly sampled values along the last axis: the central
    3-point stencil inside, second-order one-sided 4-point stencils at the two ends."""
    v = np.asarray(values, float)
    out = np.empty_like(v)
    out[..., 1:-1] = v[..., 2:] - 2 * v[..., 1:-1] + v[..., :-2]
    out[..., 0] = 2 * v[..., 0] - 5 * v[..., 1] + 4 * v[..., 2] - v[..., 3]
    out[..., -1] = 2 * v[..., -1] - 5 * v[..., -2] + 4 * v[..., -3] - v[..., -4]
    return out / dt**2


def zmp_x(masses: np.ndarray, inertias: np.ndarray, x: np.ndarray, y: np.ndarray,
          xdd: np.ndarray, ydd: np.ndarray, thetadd: np.ndarray, gravity: float = GRAVITY) -> np.ndarray:
    """Eq 6.  Arrays are (segments, samples); masses and inertias (segments,)."""
    m = masses[:, None]
    vertical = m * (ydd + gravity)
    return (np.sum(vertical * x, axis=0) - np.sum(m * xdd * y, axis=0)
            + np.sum(inertias[:, None] * thetadd, axis=0)) / np.sum(vertical, axis=0)


def stability_margin(zmp: np.ndarray, support_min: np.ndarray, support_max: np.ndarray) -> np.ndarray:
    """Signed distance from the ZMP to the nearest edge of the support interval: positive
    inside, negative outside (m)."""
    return np.minimum(zmp - support_min, support_max - zmp)


def phase_starts(contact: dict[str, np.ndarray]) -> list[int]:
    """Indices at which a new contact phase begins: which feet touch the floor changes there."""
    touching = np.stack([np.asarray(c) != 0 for c in contact.values()])
    return [int(i) for i in np.flatnonzero(np.any(touching[:, 1:] != touching[:, :-1], axis=0)) + 1]


def phasewise_second_derivative(values: np.ndarray, dt: float, starts: list[int]) -> np.ndarray:
    """Second time derivative within each contact phase (phases begin at ``starts``): a stencil
    never straddles a contact change, where a foot's touchdown or lift-off can make the velocity
    jump (an impact, whose impulse Eq 6 does not describe).  A phase shorter than the 4-point
    one-sided stencil has no acceleration of its own: NaN (a margin leaves such samples out)."""
    v = np.asarray(values, float)
    out = np.full_like(v, np.nan)
    bounds = [0] + [int(s) for s in starts if 0 < s < v.shape[-1]] + [v.shape[-1]]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a >= 4:
            out[..., a:b] = second_derivative(v[..., a:b], dt)
    return out


def zmp_of_segments(masses: np.ndarray, inertias: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
                    dt: float, starts: list[int] = ()) -> np.ndarray:
    """Eq 6 of a sampled motion: segment CoMs ``x``, ``y`` and orientations ``theta`` (segments,
    samples) at a uniform step ``dt``, differentiated twice here within each contact phase
    (``starts``: see ``phase_starts``).  The one place where Eq 6's inputs are assembled, for
    the planned motion and for every real one."""
    def dd(v):
        return phasewise_second_derivative(v, dt, list(starts))

    return zmp_x(masses, inertias, x, y, dd(x), dd(y), dd(theta))
