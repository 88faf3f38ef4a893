"""The real (delayed) trajectory of a pattern through its actuators, without the biped.

Each joint's actuator runs alone against the torque the pattern needs (the ideal-tracking
torques, as the load of Eq 12): our standalone SMA joint FMU (inputs theta_ref, tau_load ->
theta), or any FMU with the joint interface (theta_ref, theta, omega -> tau) coupled by the
master to a one-joint load I_e·θ̈ + c_r·θ̇ + tau_load = tau (Eq 12), integrated here.  The
real joint angles then give the real Cartesian motion by forward kinematics from the feet that
the pattern puts on the floor (they do not slip: there is no ground model here), and from it
the ZMP margin of the real motion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from .body import LEGS, BodyModel
from .fmu import open_fmu
from .instance import FmuInstance
from .kinematics import down, segment_orientations
from .pattern import FOOT_PHASE_SHIFT_STEPS, HEEL, SWING, TOE, Pattern, motion_columns
from .trajectory import GaitParameters

# joint-interface models of modelica/ and the standalone model (theta_ref, tau_load -> theta)
# beside them that computes the same joint's real trajectory faster
STANDALONE_SIBLING = {"SMAActuators.SMAJointActuator": "SMAJointStandalone.fmu",
                      "SMAActuators.FirstOrderLagJoint": "FirstOrderLagStandalone.fmu"}
COUPLED_STEP = 2e-4  # s: communication step of a joint-interface FMU coupled to the Eq 12 load
LOAD_DAMPING = 1e-3  # c_r of Eq 12 for the coupled one-joint load, N.m.s/rad, at least
ZETA = 0.7  # damping ratio given to the actuator-loaded joint (as the SMA sizing does, see sizing.py)


def standalone_fmu_for(entry: dict) -> tuple[Path, bool]:
    """(FMU, is_standalone) that computes the real trajectory of a joint with this actuator entry."""
    if entry.get("standalone_fmu"):
        return Path(entry["standalone_fmu"]), True
    fmu = Path(entry["fmu"])
    name = STANDALONE_SIBLING.get(open_fmu(fmu).model_name)
    if name and fmu.with_name(name).is_file():
        return fmu.with_name(name), True
    return fmu, False


def _smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def joint_trajectory(entry: dict, parameters: dict[str, float], inertia: float, time: np.ndarray,
                     theta_ref: np.ndarray, tau_load: np.ndarray, step: float, warmup: float) -> np.ndarray:
    """Real angle of one joint at ``time`` (the pattern's samples), its actuator under its load."""
    path, standalone = standalone_fmu_for(entry)
    interface = open_fmu(path)
    if not standalone:  # a stiff joint loop sampled by the master needs short steps
        step = min(step, COUPLED_STEP)
    t_comm = np.arange(0.0, time[-1] + step / 2, step)
    ref = np.interp(t_comm, time, theta_ref)
    load = np.interp(t_comm, time, tau_load)
    known = {n for n, v in interface.variables.items() if v.causality == "parameter"}
    start = {k: v for k, v in parameters.items() if k in known}
    start.update({k: v for k, v in (entry.get("parameters") or {}).items() if k in known})
    if "cs_max_step" in known:
        start.setdefault("cs_max_step", min(step, 1e-3))
    theta = np.zeros_like(t_comm)
    if standalone:
        if "I_e" in known:
            start["I_e"] = inertia
        if "theta" in interface.variables:
            start["theta"] = float(theta_ref[0])  # the joint starts in its pose
        inst = FmuInstance(interface, "real", ["theta_ref", "tau_load"], ["theta"], start, kind=entry.get("kind", "cs"),
                           max_step=min(step, 1e-3))
        inst.reset()
        inst.input_values[:] = [ref[0], load[0]]
        for _ in range(int(round(warmup / step))):  # held in the start pose while the wire warms
            inst.step(step)
        for k in range(len(t_comm)):
            inst.input_values[0], inst.input_values[1] = ref[k], load[k]
            inst.set_inputs()
            theta[k] = inst.outputs()[0]
            inst.step(step, push_inputs=False)
        inst.close()
    else:
        v = entry["variables"]
        inst = FmuInstance(interface, "real", [v["theta_ref"], v["theta"], v["omega"]], [v["tau"]], start,
                           kind=entry.get("kind", "cs"), max_step=min(step, 1e-3))
        inst.reset()
        q, w = float(ref[0]), 0.0
        damping = max(LOAD_DAMPING, 2 * ZETA * np.sqrt(max(joint_stiffness(inst, ref[0], q), 0.0) * inertia))
        substeps = max(1, int(np.ceil(step / 2e-4)))
        dt = step / substeps
        for k in range(len(t_comm)):
            theta[k] = q
            inst.input_values[:] = [ref[k], q, w]
            inst.set_inputs()
            tau = float(inst.outputs()[0])
            inst.step(step, push_inputs=False)
            for _ in range(substeps):  # Eq 12, semi-implicit Euler, the torque held over the step
                w += dt * (tau - damping * w - load[k]) / inertia
                q += dt * w
        inst.close()
    return CubicSpline(t_comm, theta)(time)


def joint_stiffness(inst: FmuInstance, theta_ref: float, theta: float, delta: float = 1e-3) -> float:
    """-d tau / d theta of a joint-interface FMU at a pose, by a central difference of its outputs
    (read with the inputs set: no step is taken)."""
    taus = []
    for q in (theta + delta, theta - delta):
        inst.input_values[:] = [theta_ref, q, 0.0]
        inst.set_inputs()
        taus.append(float(inst.outputs()[0]))
    return -(taus[0] - taus[1]) / (2 * delta)


def stance_weights(gait: GaitParameters, time: np.ndarray, contact: dict) -> dict[str, np.ndarray]:
    """How much each foot holds the robot: 1 in single support; over double support the weight
    moves smoothly from the rear (toe-rolling) foot to the front (heel-rolling) one."""
    tc, td = gait.cycle_time, gait.double_support_time
    w = {}
    for leg in LEGS:
        phi = np.mod(time + FOOT_PHASE_SHIFT_STEPS[leg] * tc, 2 * tc)
        c = contact[leg]
        w[leg] = np.select([c == SWING, c == TOE, c == HEEL], [0.0, 1 - _smooth(phi / td), _smooth((phi - tc) / td)], 1.0)
    total = w["r"] + w["l"]
    return {leg: w[leg] / np.where(total > 0, total, 1.0) for leg in LEGS}


def real_motion_from_joints(body: BodyModel, gait: GaitParameters, pattern: Pattern, joints: dict[str, np.ndarray],
                            polygon: str = "feet") -> dict[str, np.ndarray]:
    """Trace columns (as ``cosim pattern`` writes) of the motion the real joint angles make, the
    stance feet where the pattern puts them."""
    cols = pattern.columns
    weights = stance_weights(gait, pattern.time, pattern.contact)
    hip = np.zeros((2, len(pattern.time)))
    trunk = np.zeros(len(pattern.time))
    for leg in LEGS:
        foot = cols[f"foot_{leg}_theta"]
        shank = foot - joints[f"ankle_{leg}"]
        thigh = shank + joints[f"knee_{leg}"]
        ankle = np.stack([cols[f"ankle_{leg}_x"], cols[f"ankle_{leg}_y"]])
        hip_leg = ankle - body.shank_length * down(shank) - body.thigh_length * down(thigh)
        hip += weights[leg] * hip_leg
        trunk += weights[leg] * (thigh - joints[f"hip_{leg}"])
    legs = segment_orientations(trunk, joints)
    return motion_columns(body, pattern.time, hip, trunk, legs, pattern.contact, polygon)
