"""The linearly implicit joint coupling of the actuator FMUs to the biped.

An explicit coupling holds each FMU's torque over a step; a stiff actuator (a sized SMA bundle is
5-16 N·m/rad on segments of 1e-5 to 1e-2 kg·m², natural frequencies of hundreds of hertz) then
oscillates or diverges at 1 ms.  Here, at each communication point the master linearises every
actuator's torque in its joint's angle and rate,

    τ ≈ τ0 + τ̇·(t − t0) + K·(θ − θ0) + D·(ω − ω0),

K = ∂τ/∂θ and D = ∂τ/∂ω the FMU's directional derivatives,

where τ̇ is how the FMU's own states move its torque over the communication step H with its inputs
held: the FMU steps first, and (τ(t0 + H) − τ0)/H is read from it before the plant steps (a lag's
or an SMA wire's state, a delay's history; zero for a stateless PD).  At every physics step the
plant evaluates it at the *end* of the step (backward Euler in the joint's stiffness and damping),
using the robot's joint-space mass matrix M and bias forces c (gravity, Coriolis): with
semi-implicit Euler, ω⁺ = ω + h·M⁻¹(Sᵀτ − c) and θ⁺ = θ + h·ω⁺, so

    (I − h·Q·[M⁻¹]ₐₐ)·τ = τ0 + τ̇·s + K·(θ − θ0) − D·ω0 + Q·(ω − h·[M⁻¹c]ₐ),  Q = diag(h·K + D),

s the time from the communication point to the end of the step,

a 6×6 solve (a is the actuated joints), with M⁻¹ restricted to the motions that keep the feet's
contact points still (``joint_response``).  The robot's response ([M⁻¹]ₐₐ and [M⁻¹c]ₐ, with the
feet's contact points of that moment) is taken at the communication point, with K and D, and held
with them over the communication step, as a linearly implicit co-simulation holds its Jacobians
over a macro step (where the FMUs exchange at every physics step, it is the present one).  This is
the stable-PD formulation of Tan, Liu and Turk (2011) with the actuator's own K and D, and a
linearly implicit co-simulation coupling in the sense of Arnold and of Kübler and Schiehlen: the
stiffness and damping are integrated implicitly, the FMU's own states (a wire's temperature)
explicitly, FMU first (as a Gauss-Seidel co-simulation orders its subsystems): their drift over
the step at the held inputs is τ̇.  Without τ̇ (the torque's state part held over the step, and
the change it made only seen at the next point) the SMA walk exchanging every 1 ms left the
finest one (0.0625 ms) by 6-15 % of five joints' ranges before the fall; with it, by 3-6 %
(docs/cosimulation.md: the sixth, a swinging foot's undamped mode, is about 19 % off with both).  What
the prediction leaves out: contacts that begin or end within the step, friction limits, the
reference's motion within the step (held, like every input), and how the FMU's states answer the
joint's motion *within* the step (an SMA joint's martensite fraction, which a deflection moves: 20
ms after one the joint pushes back with 0.28-0.40 of its elastic K, benchmarks/sma_stiffness.py).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, field

import numpy as np

from .. import native

try:
    from . import _coupling
except ImportError:  # not compiled: ImplicitStep.at_point computes in numpy
    _coupling = None


@dataclass
class LinearTorque:
    """Each actuated joint's torque linearised at a communication point (arrays over the joints)."""

    tau0: np.ndarray
    stiffness: np.ndarray   # K = dτ/dθ, N·m/rad (negative for a spring)
    damping: np.ndarray     # D = dτ/dω, N·m·s/rad (negative for a damper)
    theta0: np.ndarray
    omega0: np.ndarray
    point: int = 0          # which communication point this is (the plant takes its response there)
    rate: np.ndarray | None = None  # τ̇, N·m/s: the FMU's torque drift over the step at held inputs (None: 0)


def joint_response(mass_matrix: np.ndarray, contact_jacobian: np.ndarray | None, bias: np.ndarray,
                   actuated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What ``implicit_torque`` needs of C = M⁻¹ − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁺ J M⁻¹, the plant's M⁻¹
    restricted to motions that keep the contact points still (a foot on the floor makes its ankle
    turn the whole body, not the foot; predicted without it, a stance joint would see only the
    foot's inertia): [C]ₐₐ, how the actuated joints accelerate under their own torques, and [C·c]ₐ,
    under the bias forces c.  C·[Sᵀ c] = M⁻¹B − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J M⁻¹B, B = [Sᵀ c], in two solves
    (one factorisation of M for B and Jᵀ together) and no inverse: this runs at every communication
    point (every physics step where the FMUs exchange at each), and small numpy calls cost more
    than their flops."""
    n, k = len(mass_matrix), len(actuated)
    selector = np.zeros((n, k + 1))
    selector[actuated, np.arange(k)] = 1.0
    selector[:, k] = bias
    if contact_jacobian is None or not len(contact_jacobian):
        response = np.linalg.solve(mass_matrix, selector)
    else:
        both = np.linalg.solve(mass_matrix, np.hstack([selector, contact_jacobian.T]))
        response, mj = both[:, :k + 1], both[:, k + 1:]
        a = contact_jacobian @ mj
        # two points on one rigid sole are redundant constraints: a tiny regularisation keeps the
        # solve well posed (a least-norm answer, as a pseudo-inverse gives, at a fraction of its cost)
        a.flat[::len(a) + 1] += 1e-9 * np.trace(a) / len(a)
        response = response - mj @ np.linalg.solve(a, contact_jacobian @ response)
    rows = response[actuated]
    return rows[:, :k], rows[:, k]


def implicit_torque(linear: LinearTorque, theta: np.ndarray, omega: np.ndarray, m_aa: np.ndarray,
                    drift: np.ndarray, h: float, elapsed: float | None = None) -> np.ndarray:
    """The torques that the linearised actuators apply over a step of ``h`` from (θ, ω), evaluated
    at the end of the step, ``elapsed`` after the communication point (h: the first step; see the
    module); ``m_aa`` and ``drift`` the joints' response to their torques and to the bias forces
    (``joint_response``)."""
    q, system = _step_system(linear, m_aa, h)
    rhs = (linear.tau0 + linear.stiffness * (theta - linear.theta0) - linear.damping * linear.omega0
           + q * (omega - h * drift))
    if linear.rate is not None:
        rhs = rhs + linear.rate * (h if elapsed is None else elapsed)
    return np.linalg.solve(system, rhs)


def _step_system(linear: LinearTorque, m_aa: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Q = diag(h·K + D) (as its diagonal) and the step's matrix A = I − h·Q·[C]ₐₐ (the module's)."""
    q = h * linear.stiffness + linear.damping
    system = -h * q[:, None] * m_aa
    system.flat[::len(system) + 1] += 1.0
    return q, system


@dataclass(frozen=True)
class ImplicitStep:
    """``implicit_torque`` prepared once per communication point: with K, D, τ̇, the response and h
    held over the communication step, the torque is affine in the step's (θ, ω) and in s, the time
    from the communication point to the end of the step,

        τ = A⁻¹·(τ0 − K·θ0 − D·ω0 − h·Q·[C·c]ₐ) + A⁻¹·τ̇·s + A⁻¹·K·θ + A⁻¹·Q·ω,  A = I − h·Q·[C]ₐₐ,

    so each physics step costs two 6×6 products instead of a solve (the same torques to rounding)."""

    offset: np.ndarray      # A⁻¹·(τ0 − K·θ0 − D·ω0 − h·Q·[C·c]ₐ)
    by_time: np.ndarray     # A⁻¹·τ̇
    by_theta: np.ndarray    # A⁻¹·diag(K)
    by_omega: np.ndarray    # A⁻¹·diag(Q)
    # the four packed as _coupling.prepare wrote them, where the C path made them: then each
    # physics step's torque is one C call (about 1 µs against numpy's 5)
    packed: np.ndarray | None = field(default=None, compare=False, repr=False)

    @classmethod
    def prepare(cls, linear: LinearTorque, m_aa: np.ndarray, drift: np.ndarray, h: float) -> "ImplicitStep":
        q, system = _step_system(linear, m_aa, h)
        n = len(q)
        rhs = np.zeros((n, 2 * n + 2))  # one solve for the four: [constant | τ̇ | diag(K) | diag(Q)]
        rhs[:, 0] = linear.tau0 - linear.stiffness * linear.theta0 - linear.damping * linear.omega0 - h * q * drift
        if linear.rate is not None:
            rhs[:, 1] = linear.rate
        rhs[np.arange(n), 2 + np.arange(n)] = linear.stiffness
        rhs[np.arange(n), 2 + n + np.arange(n)] = q
        x = np.linalg.solve(system, rhs)
        return cls(x[:, 0], x[:, 1], x[:, 2:n + 2], x[:, n + 2:])

    @classmethod
    def at_point(cls, mass_matrix: np.ndarray, contact_jacobian: np.ndarray | None, bias: np.ndarray,
                 actuated: np.ndarray, linear: LinearTorque, h: float) -> "ImplicitStep":
        """``joint_response``, then ``prepare``: what the plant computes at each communication point.
        In one C call (``_coupling.c``: the same equations, LAPACK's dgesv from SciPy for the three
        solves) where the extension is compiled, since here numpy's per-call cost exceeds the work
        (about 100 µs of the 175 the lockstep spent at a point); else in numpy.  Equal to rounding
        (tested)."""
        dgesv = _dgesv()
        if dgesv is None:
            m_aa, drift = joint_response(mass_matrix, contact_jacobian, bias, actuated)
            return cls.prepare(linear, m_aa, drift, h)
        k = len(actuated)
        contacts = contact_jacobian is not None and len(contact_jacobian) > 0
        out = np.empty(2 * k + 2 * k * k)
        info = _coupling.prepare(dgesv, np.ascontiguousarray(mass_matrix, dtype=np.float64),
                                 np.ascontiguousarray(bias, dtype=np.float64),
                                 np.ascontiguousarray(contact_jacobian, dtype=np.float64) if contacts else None,
                                 np.ascontiguousarray(actuated, dtype=np.int64), linear.tau0, linear.stiffness,
                                 linear.damping, linear.theta0, linear.omega0, linear.rate, float(h), out)
        if info:
            raise np.linalg.LinAlgError(f"the implicit coupling's solve failed (LAPACK dgesv info {info})")
        return cls(out[:k], out[k:2 * k], out[2 * k:2 * k + k * k].reshape(k, k), out[2 * k + k * k:].reshape(k, k),
                   packed=out)

    def torque(self, theta: np.ndarray, omega: np.ndarray, elapsed: float) -> np.ndarray:
        """At the end of a step ``elapsed`` after the communication point."""
        if self.packed is not None:
            result = np.empty(len(self.offset))
            _coupling.torque(self.packed, theta, omega, float(elapsed), result)
            return result
        return self.offset + self.by_time * elapsed + self.by_theta @ theta + self.by_omega @ omega


@functools.lru_cache(maxsize=None)
def _lapack_dgesv() -> int | None:
    """The address of LAPACK's dgesv as SciPy exports it for Cython (``scipy.linalg.cython_lapack``),
    or None where that is missing."""
    try:
        from scipy.linalg import cython_lapack

        capsule = cython_lapack.__pyx_capi__["dgesv"]
    except (ImportError, AttributeError, KeyError):
        return None
    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype, api.PyCapsule_GetName.argtypes = ctypes.c_char_p, [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return api.PyCapsule_GetPointer(capsule, api.PyCapsule_GetName(capsule)) or None


def _dgesv() -> int | None:
    """dgesv's address for the C path, or None for numpy's: not compiled, no SciPy LAPACK, or
    ``COSIM_NO_BATCH=1`` (which turns off every C path of cosim)."""
    if _coupling is None or not native.enabled():
        return None
    return _lapack_dgesv()
