"""The real (delayed) joint trajectories of a pattern through its actuators, without the biped.

Each joint's actuator runs alone against the load the pattern puts on it (Eq 12, see
``load.py``): the standalone model beside the joint's FMU (inputs theta_ref, tau_load ->
theta; Eq 12 integrated inside the FMU), or, for any other FMU with the joint interface
(theta_ref, theta, omega -> tau), the FMU coupled by this module to the one-joint load of
Eq 12.  What the real joint angles make of the robot's motion is ``model/real_motion.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..fmi.batch import InstanceBatch
from ..fmi.instance import FmuInstance, FmuRunError
from ..model.energy import CURRENT, POWER  # what the drive draws (the SMA siblings report them)
from .load import JOINT_DAMPING, eq12_implicit_rate
from .spec import PREVIEW_ROLES, ActuatorSpec, preview_inputs

LOAD_STEP = 1e-3  # s: the coupled one-joint load's integration step within a communication step
# s: the longest RK4 substep of an actuator FMU here (cs_max_step, or ours for ME).  Measured on
# the paper grid's 24 candidates that reach this stage, against 0.25 ms: 1 ms moves their real
# margins by at most 0.93 %, 2.5 ms by 3.9 % and 5 ms by 5.9 % (for 1.8 and 2.5 times less work,
# before the FMUs' generated C evaluated common subexpressions once: now the stage costs little)
SUBSTEP = 1e-3
WARMUP_SETTLE = 5.0  # time constants: a lag held in the start pose settles within e^-5 of it


def warmup_seconds(warmup: float, time_constant: float, settle: float = WARMUP_SETTLE) -> float:
    """How long the actuators are held in the start pose before the walk: the warm-up, or
    ``settle`` times the longest time constant (Eq 17) an actuator reports if longer, so a lag
    starts within e^-settle of the pose instead of from its own start value; none if the warm-up
    is 0.  The plant's fixture (``master.drives.WarmupFixture``) and the fast path's coupled joint
    hold alike."""
    return max(warmup, settle * time_constant) if warmup > 0 else 0.0


@dataclass(frozen=True)
class RealJoint:
    """One joint's run through its actuator alone, at the pattern's samples."""

    theta: np.ndarray                 # rad: the real joint angle
    power: np.ndarray | None          # W into the drive's wires, where the standalone model reports it
    current: np.ndarray | None        # A the drive draws, where it reports it


def joint_trajectory(spec: ActuatorSpec, sized: dict[str, float], inertia: float, time: np.ndarray,
                     theta_ref: np.ndarray, tau_load: np.ndarray, step: float, warmup: float,
                     planned: np.ndarray | None = None) -> np.ndarray:
    """Real angle of one joint at ``time`` (the pattern's samples), its actuator under its load
    ``tau_load`` (Eq 12's τ_g), with the sizing's start values ``sized``; ``planned``: the joint
    torque the pattern needs, for a drive that previews it (default: ``tau_load``)."""
    return joint_run(spec, sized, inertia, time, theta_ref, tau_load, step, warmup, planned).theta


def joint_run(spec: ActuatorSpec, sized: dict[str, float], inertia: float, time: np.ndarray,
              theta_ref: np.ndarray, tau_load: np.ndarray, step: float, warmup: float,
              planned: np.ndarray | None = None) -> RealJoint:
    """``joint_trajectory`` with what the drive draws: the standalone model's electrical power and
    current at ``time`` where it reports them (None otherwise, and for a coupled FMU)."""
    model = spec.standalone or spec.interface
    t_comm = np.arange(0.0, time[-1] + step / 2, step)
    ref = np.interp(t_comm, time, theta_ref)
    load = np.interp(t_comm, time, tau_load)
    start = spec.real_parameters(sized, model)
    if model.has("cs_max_step", "parameter"):
        start.setdefault("cs_max_step", min(step, SUBSTEP))
    # a drive with preview inputs sees the pattern its preview_time ahead (held at the end)
    later = t_comm + spec.preview_time(sized, model)
    needed = tau_load if planned is None else planned
    ahead = {"theta_ref_ahead": np.interp(later, time, theta_ref), "tau_ref_ahead": np.interp(later, time, needed)}
    # before the walk (a warm-up, an initialisation) the previews hold the start's values: a held
    # steady state has no future to lead
    ahead_start = {"theta_ref_ahead": float(theta_ref[0]), "tau_ref_ahead": float(needed[0])}
    drawn = {}
    if spec.standalone is not None:
        theta, drawn = _standalone(spec, model, start, inertia, ref, load, step, warmup, float(theta_ref[0]), ahead,
                                   ahead_start)
    else:
        theta = _coupled(spec, start, inertia, ref, load, step, ahead, ahead_start, warmup)
    bad = np.flatnonzero(~np.isfinite(theta))
    if len(bad):  # a NaN or an infinity from the FMU: say which, not where the spline chokes on it
        raise FmuRunError(f"{model.path} (instance real): the joint angle of {spec.joint} is not finite "
                          f"({theta[bad[0]]}) at t = {t_comm[bad[0]]:.6g} s")
    # the power is read at the communication points, where the drive switches: sampled, not
    # splined, so a switched heating pulse keeps its area
    at = (lambda name: np.interp(time, t_comm, drawn[name]) if name in drawn else None)
    return RealJoint(CubicSpline(t_comm, theta)(time), at(POWER), at(CURRENT))


def _standalone(spec: ActuatorSpec, model, start: dict, inertia: float, ref: np.ndarray, load: np.ndarray,
                step: float, warmup: float, theta0: float, ahead: dict[str, np.ndarray],
                ahead_start: dict[str, float]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The standalone model (Eq 12 inside the FMU), warmed in the start pose first: the joint
    angle at each communication point, and the drive's power and current where it reports them."""
    if model.has("I_e", "parameter"):
        start["I_e"] = inertia
    if model.variables["theta"].start is not None:  # a state (not a delayed output): the joint starts in its pose
        start["theta"] = theta0
    previews = preview_inputs(model)
    inputs = ["theta_ref", "tau_load"] + previews
    drawn = [n for n in (POWER, CURRENT) if model.has(n, "output")]
    inst = FmuInstance(model, "real", inputs, ["theta"] + drawn, start, kind=spec.kind, max_step=min(step, SUBSTEP))
    out = np.zeros((len(ref), 1 + len(drawn)))
    try:
        inst.reset()
        # held in the start pose while the wire warms, the previews at the start's values
        inst.input_values[:] = [ref[0], load[0]] + [ahead_start[r] for r in previews]
        inst.step_held(int(round(warmup / step)), step, what="the warm-up")
        rows = np.column_stack([ref, load] + [ahead[r] for r in previews])
        batch = InstanceBatch.of_one(inst)
        if batch is not None:  # the loop below, made from C (fmi/batch.py)
            out[:] = batch.series(rows, step)
        else:
            for k, row in enumerate(rows):
                inst.input_values[:] = row
                inst.set_inputs()
                out[k] = inst.outputs()
                inst.step(step, push_inputs=False)
    finally:
        inst.close()
    return out[:, 0], {name: out[:, 1 + i] for i, name in enumerate(drawn)}


def _coupled(spec: ActuatorSpec, start: dict, inertia: float, ref: np.ndarray, load: np.ndarray,
             step: float, ahead: dict[str, np.ndarray], ahead_start: dict[str, float], warmup: float = 0.0) -> np.ndarray:
    """A joint-interface FMU coupled to Eq 12's one-joint load with the master's linearly
    implicit coupling (``plant/coupling.py``): at each communication point the torque τ0 and its
    K = ∂τ/∂θ, D = ∂τ/∂ω from the FMU, the FMU stepped and its torque's drift τ̇ over the step read,
    then the load integrated in 1 ms substeps with the linearised torque evaluated at the end of
    each (stable for any actuator stiffness)."""
    v = spec.variables
    previews = [r for r in spec.roles if r in PREVIEW_ROLES]
    has_rate = "omega" in spec.roles  # omega may be left unmapped: the torque then has no dtau/domega
    lag = ["time_constant"] if spec.interface.has("time_constant", "calculatedParameter") else []
    inst = FmuInstance(spec.interface, "real", [v[r] for r in spec.roles], [v["tau"]] + lag, start,
                       kind=spec.kind, max_step=min(step, SUBSTEP))
    n = 3 if has_rate else 2  # the joint interface's inputs come first: theta_ref, theta[, omega]
    theta = np.zeros_like(ref)
    try:
        inst.input_values[:] = [ref[0], ref[0], 0.0][:n] + [ahead_start[r] for r in previews]
        inst.reset()
        # held in the start pose first, as the plant's fixture holds it
        held = warmup_seconds(warmup, float(inst.outputs()[1]) if lag else 0.0)
        if held > 0:
            inst.step_held(int(round(held / step)), step, what="the warm-up")
        q, w = float(ref[0]), 0.0
        # Eq 12's c_r: the plant's joint damping; the FMU's own damping is in its torque (D below)
        damping = JOINT_DAMPING
        substeps = max(1, int(np.ceil(step / LOAD_STEP - 1e-9)))
        dt = step / substeps
        for k in range(len(ref)):
            theta[k] = q
            inst.input_values[:n] = [ref[k], q, w][:n]
            for i, r in enumerate(previews, start=n):
                inst.input_values[i] = ahead[r][k]
            inst.set_inputs()
            tau0 = float(inst.outputs()[0])
            stiffness, rate = inst.derivative(0, 1), (inst.derivative(0, 2) if has_rate else 0.0)
            q0, w0 = q, w
            inst.step(step, push_inputs=False)
            tau_rate = (inst.output(0) - tau0) / step  # the FMU stepped first: its states' share (coupling.py)
            for i in range(1, substeps + 1):
                w = eq12_implicit_rate(w, dt, tau0 + tau_rate * i * dt + stiffness * (q - q0) - rate * w0,
                                       stiffness * dt + rate, load[k], damping, inertia)
                q += dt * w
    finally:
        inst.close()
    return theta

