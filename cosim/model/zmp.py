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

from ..errors import UserError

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


STENCIL = 4  # samples: the one-sided stencil of ``second_derivative``


def phase_bounds(n: int, starts: list[int]) -> list[tuple[int, int]]:
    """The contact phases of ``n`` samples beginning at ``starts``, as (first, end) index pairs."""
    cuts = [0] + sorted({int(s) for s in starts if 0 < s < n}) + [n]
    return list(zip(cuts[:-1], cuts[1:]))


def instants(n: int, starts: list[int]) -> np.ndarray:
    """Samples in a contact phase shorter than the ``STENCIL``: instants of a contact change (a
    foot landing flat as the other lifts, a bounce, a phase that begins at the run's last
    sample), where the motion's velocity can jump and Eq 6 has no acceleration to use."""
    mask = np.zeros(n, bool)
    for a, b in phase_bounds(n, starts):
        if b - a < STENCIL:
            mask[a:b] = True
    return mask


def phasewise_second_derivative(values: np.ndarray, dt: float, starts: list[int]) -> np.ndarray:
    """Second time derivative within each contact phase (phases begin at ``starts``): a stencil
    never straddles a contact change, where a foot's touchdown or lift-off can make the velocity
    jump (an impact, whose impulse Eq 6 does not describe).  The ``instants`` (phases shorter than
    the stencil) have none: NaN there, which every margin leaves out by name (``evaluated``)."""
    v = np.asarray(values, float)
    out = np.full_like(v, np.nan)
    for a, b in phase_bounds(v.shape[-1], list(starts)):
        if b - a >= STENCIL:
            out[..., a:b] = second_derivative(v[..., a:b], dt)
    return out


class NonFiniteSample(UserError, ValueError):
    """A margin, verdict or summary would be computed from a sample that is not finite: one line
    naming the quantity and the time (exit 2); a sweep records it as that candidate's error."""


def check_finite(time: np.ndarray, values: np.ndarray, what: str, infinite_ok: bool = False,
                 where: np.ndarray | None = None) -> None:
    """Refuse a NaN sample (and an infinite one unless ``infinite_ok``: a margin is -inf where no
    foot supports, a verdict of its own) among the samples ``where`` (default: all), naming what
    it is, the first such time and sample."""
    values = np.asarray(values, float)
    bad = np.isnan(values) if infinite_ok else ~np.isfinite(values)
    if where is not None:
        bad &= where
    if bad.any():
        k = int(np.argmax(bad))
        raise NonFiniteSample(f"{what} is not finite ({values[k]}) at t = {time[k]:.3f} s (sample {k} of {len(values)})")


def zmp_of_segments(masses: np.ndarray, inertias: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
                    dt: float, starts: list[int] = ()) -> np.ndarray:
    """Eq 6 of a sampled motion: segment CoMs ``x``, ``y`` and orientations ``theta`` (segments,
    samples) at a uniform step ``dt``, differentiated twice here within each contact phase
    (``starts``: see ``phase_starts``).  The one place where Eq 6's inputs are assembled, for
    the planned motion and for every real one."""
    def dd(v):
        return phasewise_second_derivative(v, dt, list(starts))

    return zmp_x(masses, inertias, x, y, dd(x), dd(y), dd(theta))
