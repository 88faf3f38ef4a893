"""The six actuators on one chain (``filter.real_trajectory: chain``): the joint-interface FMUs
stepped together against the chain's linearised dynamics (``model/chain.py``), the root foot
flat where it stands and the other foot's heel and toe on the floor only while the floor pushes.

Where ``real.py`` runs each joint alone on Eq 12's one-joint load, here the joints share one
mass matrix: a joint that gives under its load moves its neighbours' loads, and in double
support the two feet close the chain.  Each communication step: every FMU's torque τ0 with its
∂τ/∂θ and ∂τ/∂ω at the chain's state, the FMUs stepped, their torques' drift over the step read
(the master's linearly implicit coupling, ``plant/coupling.py``, as ``real._coupled`` does), then
the chain integrated in substeps by the trapezoidal rule with the torques linear in the new
state, solved with the contacts as equality constraints (a KKT system).  (Implicit Euler there
left the chain's margins dependent on the substep: docs/judges.md, "The chain".)

**Contact.** The root foot is fixed (in double support the rear one, until the pattern lifts it;
then the front one, and the rear one is the other foot).  The root changes at a communication
point, the last before the pattern lifts the rear foot, and the new root stands as it stood then
(at its own pitch, its ankle where it was): the chain's pose does not jump.  The other foot's
points are taken from the chain's pose at each communication point and carried through the
substeps by their Jacobian.  The other foot's heel and toe are two
unilateral points: a point at or under the floor touches it, held where it touched (it does not
slide while another point holds; alone it may slide when sticking would need the floor to pull);
a touching point lets go when the floor would have to pull it.  The set is chosen per substep
among the four (both, heel, toe, none): the first in which every touching point is pushed and no
free point goes further into the floor.  A point's depth is driven back to the floor at
``DEPTH_RATE`` (a Baumgarte term), so the linearisation's drift does not accumulate.

**Loads.** The chain moves under its actuators, gravity and the floor alone: the floor's forces
are the contact's own (the KKT multipliers), not the pattern's.  (Linearised as errors about the
pattern, with the pattern's sustained torques and the floor forces they imply as the reference,
the chain had carried whatever those torques differ from its own dynamics of the pattern as a
load: the sustained torque is smoothed over each contact change, so just after a lift-off it
lifted the rear foot early; docs/judges.md, "The chain".)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..fmi.instance import FmuInstance, FmuRunError
from ..model.body import JOINTS, LEGS
from ..model.chain import chain_matrices, rooted_pose, stance_roots
from ..model.motion import FLAT, HEEL, SWING, TOE
from .real import SUBSTEP, warmup_seconds
from .spec import PREVIEW_ROLES, ActuatorSpec

CHAIN_STEP = 1e-3  # s: the chain's substep within a communication step (the one-joint load's LOAD_STEP)
DEPTH_RATE = 100.0  # 1/s: a touching point's depth (and slide) is driven back at this rate, ten substeps
# the contact sets tried per substep, after the one the foot is in: every touching point pushed
# and no free point going further into the floor
CONTACT_SETS = (("heel", "toe"), ("heel",), ("toe",), ())
_ROW = {"heel": (0, 1), "toe": (2, 3)}  # a point's x and y rows in chain.POINTS
_HEIGHTS = np.array([0.0, 1.0, 0.0, 1.0])  # the y rows
_CODE = {frozenset(("heel", "toe")): FLAT, frozenset(("heel",)): HEEL, frozenset(("toe",)): TOE, frozenset(): SWING}


@dataclass(frozen=True)
class ChainRun:
    """The chain's real motion at the pattern's samples."""

    joints: dict[str, np.ndarray]   # rad: the real joint angles
    root: np.ndarray                # per sample: the leg whose foot stands fixed ("r" or "l")
    root_ankle: np.ndarray          # (2, n) m: where that foot's ankle stands
    root_tilt: np.ndarray           # (n,) rad: that foot's pitch beyond the pattern's, as it was when it became the root
    other_contact: np.ndarray       # per sample: the other foot's contact code (motion.SWING/TOE/HEEL/FLAT)
    torque: dict[str, np.ndarray]   # N m: each actuator's torque
    rate: dict[str, np.ndarray]     # rad/s: each joint's rate


def chain_run(body, specs: dict[str, ActuatorSpec], sized: dict[str, dict[str, float]], time: np.ndarray,
              columns: dict[str, np.ndarray], contact: dict[str, np.ndarray], sustained: dict[str, np.ndarray],
              step: float, warmup: float) -> ChainRun:
    """The six actuators ``specs`` (with the sizing's start values ``sized``) driving the chain
    through the pattern (its ``time``, trace ``columns`` and per-leg ``contact`` codes), loaded
    as the pattern's ``sustained`` torques say, at communication step ``step``."""
    t_comm = np.arange(0.0, time[-1] + step / 2, step)
    substeps = max(1, int(np.ceil(step / CHAIN_STEP - 1e-9)))
    dt = step / substeps
    t_sub = np.arange(0.0, t_comm[-1] + dt / 2, dt)
    at = (lambda series: np.interp(t_sub, time, series))
    planned = np.stack([at(columns[j]) for j in JOINTS], axis=1)
    on = {leg: np.interp(t_sub, time, contact[leg]).round() != SWING for leg in LEGS}
    # the root changes at a communication point, where the chain's state is recorded (so the motion
    # is rebuilt on the root the chain stood on): the last one before the pattern lifts the rear
    # foot, still in double support, where either foot may be the root
    last = np.minimum((np.arange(len(t_sub)) // substeps + 1) * substeps - 1, len(t_sub) - 1)
    root = stance_roots(on["r"], on["l"])[last]
    n = len(t_sub)
    mass, stiff = np.zeros((n, 6, 6)), np.zeros((n, 6, 6))
    jac, points, grav = np.zeros((n, 4, 6)), np.zeros((n, 4)), np.zeros((n, 6))
    for leg in LEGS:
        sel = root == leg
        if sel.any():
            m = chain_matrices(body, {j: planned[sel, c] for c, j in enumerate(JOINTS)}, leg,
                               np.interp(t_sub[sel], time, columns[f"foot_{leg}_theta"]))
            mass[sel], stiff[sel], jac[sel], points[sel], grav[sel] = m.mass, m.stiffness, m.jacobian, m.points, m.gravity
    instances = [_instance(specs[j], sized.get(j, {}), step) for j in JOINTS]
    previews = [[r for r in specs[j].roles if r in PREVIEW_ROLES] for j in JOINTS]
    ahead = [_previews(specs[j], sized.get(j, {}), time, columns[j], sustained[j], t_comm) for j in JOINTS]
    q, w = planned[0].copy(), np.zeros(6)
    current = root[0]
    root_ankle = np.array([columns[f"ankle_{current}_x"][0], columns[f"ankle_{current}_y"][0]])
    # the root's pitch beyond the pattern's: 0 from the flat start; a foot that becomes the root
    # while it stands pitched (the front foot still on its heel) keeps that pitch, so the chain's
    # pose does not jump at the change of root (the support rule reads it: a root pitched past
    # FLAT_FOOT_PITCH supports only at its lower end).  Geometrically it is the root ankle's
    # angle less the tilt (rooted_pose: shank = pitch - ankle), so ``lean`` shifts the joints the
    # kinematics and gravity see, not the ones the actuators drive
    tilt = 0.0
    lean = np.zeros(6)
    touching: dict[str, float] = {}
    n_comm = len(t_comm)
    out_q, out_tau, out_w = np.zeros((n_comm, 6)), np.zeros((n_comm, 6)), np.zeros((n_comm, 6))
    out_root, out_ankle, out_other = np.empty(n_comm, dtype="<U1"), np.zeros((n_comm, 2)), np.zeros(n_comm)
    out_tilt = np.zeros(n_comm)
    try:
        for c, inst in enumerate(instances):  # held in the start pose first, as the plant's fixture holds it
            inst.input_values[:] = [planned[0, c], planned[0, c], 0.0][:_n(specs[JOINTS[c]])] + \
                [ahead[c][1][r] for r in previews[c]]
            inst.reset()
            lag = specs[JOINTS[c]].interface.has("time_constant", "calculatedParameter")
            held = warmup_seconds(warmup, float(inst.outputs()[1]) if lag else 0.0)
            if held > 0:
                inst.step_held(int(round(held / step)), step, what="the warm-up")
        ref = np.stack([np.interp(t_comm, time, columns[j]) for j in JOINTS], axis=1)
        for k in range(n_comm):
            p = min(k * substeps, n - 1)
            switched = root[p] != current
            if switched:  # the pattern lifts the rear foot: the front one is the root now
                old = rooted_pose(body, {j: np.array([q[c]]) for c, j in enumerate(JOINTS)}, current,
                                  np.array([np.interp(t_sub[p], time, columns[f"foot_{current}_theta"]) + tilt]))
                root_ankle = root_ankle + old.positions[f"ankle_{root[p]}"][:, 0]
                tilt = float(old.orientations[f"foot_{root[p]}"][0]
                             - np.interp(t_sub[p], time, columns[f"foot_{root[p]}_theta"]))
                current = root[p]
                lean = np.zeros(6)
                lean[JOINTS.index(f"ankle_{current}")] = -tilt
            # the other foot's points where the chain's pose puts them, once a step: the Jacobian
            # carries them through the step's substeps (the linearisation about the pattern alone
            # is second order off, tens of micrometres at the errors of a slow walk)
            exact = rooted_pose(body, {j: np.array([q[c]]) for c, j in enumerate(JOINTS)}, current,
                                np.array([np.interp(t_sub[p], time, columns[f"foot_{current}_theta"]) + tilt]))
            offset = exact.points[:, 0] - points[p] - jac[p] @ (q + lean - planned[p])
            if switched:
                here = exact.points[:, 0] + root_ankle[1] * _HEIGHTS
                touching = {"heel": here[0], "toe": here[2]}  # the old root, on the floor where it stood
            out_q[k], out_w[k], out_root[k], out_ankle[k], out_tilt[k] = q, w, current, root_ankle, tilt
            out_other[k] = _CODE[frozenset(touching)]
            tau0, dq, dw = np.zeros(6), np.zeros(6), np.zeros(6)
            for c, inst in enumerate(instances):
                m = _n(specs[JOINTS[c]])
                inst.input_values[:m] = [ref[k, c], q[c], w[c]][:m]
                for i, r in enumerate(previews[c], start=m):
                    inst.input_values[i] = ahead[c][0][r][k]
                inst.set_inputs()
                tau0[c] = float(inst.outputs()[0])
                dq[c] = inst.derivative(0, 1)
                dw[c] = inst.derivative(0, 2) if m == 3 else 0.0
            out_tau[k] = tau0
            q0, w0 = q.copy(), w.copy()
            drift = np.zeros(6)
            for c, inst in enumerate(instances):
                inst.step(step, push_inputs=False)
                drift[c] = (inst.output(0) - tau0[c]) / step  # the FMU stepped first: its states' share
            for i in range(1, substeps + 1):
                s = min(k * substeps + i, n - 1)  # the substep's end
                p = s - 1                          # its start, where the chain's matrices are taken
                # the other foot's heel x, y and toe x, y, linear in the joints' errors, from the
                # root's ankle (its height above the floor where it really stands: a tilted root's
                # ankle is not at the pattern's height)
                here = points[p] + jac[p] @ (q + lean - planned[p]) + offset + root_ankle[1] * _HEIGHTS
                # the trapezoidal rule: A w⁺ = b (+ the contacts' forces), the forces at the substep's
                # midpoint θ + dt (w + w⁺)/4, linear in w⁺; second order, and it does not damp the
                # chain's fast modes (a foot about its ankle) as implicit Euler's ω dt / 2 did
                a = mass[p] / dt - dt / 4 * np.diag(dq) - np.diag(dw) / 2 + dt / 4 * stiff[p]
                middle = q + dt / 4 * w
                b = (mass[p] @ w / dt + tau0 + drift * (i - 0.5) * dt + dq * (middle - q0) + dw * (w / 2 - w0)
                     - grav[p] - stiff[p] @ (middle + lean - 0.5 * (planned[p] + planned[s])))
                before = w
                touching, w = _contact(a, b, jac[p], here, touching, dt)
                q = q + dt / 2 * (before + w)
    finally:
        for inst in instances:
            inst.close()
    bad = np.flatnonzero(~np.isfinite(out_q).all(axis=1))
    if len(bad):
        raise FmuRunError(f"the chain's joint angles are not finite at t = {t_comm[bad[0]]:.6g} s")
    k = np.clip(np.searchsorted(t_comm, time, side="right") - 1, 0, n_comm - 1)
    spline = (lambda series: CubicSpline(t_comm, series)(time))
    return ChainRun({j: spline(out_q[:, c]) for c, j in enumerate(JOINTS)}, out_root[k], out_ankle[k].T, out_tilt[k],
                    out_other[k].astype(int), {j: np.interp(time, t_comm, out_tau[:, c]) for c, j in enumerate(JOINTS)},
                    {j: np.interp(time, t_comm, out_w[:, c]) for c, j in enumerate(JOINTS)})


def _n(spec: ActuatorSpec) -> int:
    """How many of the joint interface's inputs come first: theta_ref, theta[, omega]."""
    return 3 if "omega" in spec.roles else 2


def _instance(spec: ActuatorSpec, sized: dict[str, float], step: float) -> FmuInstance:
    v = spec.variables
    start = spec.real_parameters(sized, spec.interface)
    if spec.interface.has("cs_max_step", "parameter"):
        start.setdefault("cs_max_step", min(step, SUBSTEP))
    lag = ["time_constant"] if spec.interface.has("time_constant", "calculatedParameter") else []
    return FmuInstance(spec.interface, "chain", [v[r] for r in spec.roles], [v["tau"]] + lag, start,
                       kind=spec.kind, max_step=min(step, SUBSTEP))


def _previews(spec: ActuatorSpec, sized: dict, time: np.ndarray, theta_ref: np.ndarray, needed: np.ndarray,
              t_comm: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """A previewing drive's inputs at the communication points (the pattern its preview_time
    ahead) and before the walk (held at the start's values), as ``real.joint_run`` gives them."""
    later = t_comm + spec.preview_time(sized, spec.interface)
    return ({"theta_ref_ahead": np.interp(later, time, theta_ref), "tau_ref_ahead": np.interp(later, time, needed)},
            {"theta_ref_ahead": float(theta_ref[0]), "tau_ref_ahead": float(needed[0])})


def _contact(a: np.ndarray, b: np.ndarray, jac: np.ndarray, here: np.ndarray, touching: dict[str, float],
             dt: float) -> tuple[dict[str, float], np.ndarray]:
    """The other foot's contact set for one substep and the joints' new rates under it."""
    sets = [tuple(touching)] + [s for s in CONTACT_SETS if set(s) != set(touching)]
    # sticking first: a point slides only where no set holds it still
    for points, stick in [(s, True) for s in sets] + [(s, False) for s in sets if s]:
        held = {pt: touching.get(pt, here[_ROW[pt][0]]) for pt in points}
        rate, pushed = _solve(a, b, jac, here, held, stick)
        # a free point may not go further into the floor (0.1 µm: the solve's round-off)
        deeper = any(here[_ROW[pt][1]] + dt * (jac[_ROW[pt][1]] @ rate) < min(0.0, here[_ROW[pt][1]]) - 1e-7
                     for pt in ("heel", "toe") if pt not in held)
        if pushed and not deeper:
            return held, rate
    held = {pt: touching.get(pt, here[_ROW[pt][0]]) for pt in ("heel", "toe")}  # none consistent: both hold
    return held, _solve(a, b, jac, here, held, True)[0]


def _solve(a, b, jac, here, held: dict[str, float], stick: bool) -> tuple[np.ndarray, bool]:
    """The new rates with the ``held`` points on the floor (the first also held in x if
    ``stick``), and whether the floor pushes every one of them."""
    rows, rhs = [], []
    for pt in held:  # each touching point's depth back to the floor
        rows.append(jac[_ROW[pt][1]])
        rhs.append(-DEPTH_RATE * here[_ROW[pt][1]])
    first = next(iter(held), None) if stick else None
    if first is not None:  # and the foot held where it touched
        rows.append(jac[_ROW[first][0]])
        rhs.append(-DEPTH_RATE * (here[_ROW[first][0]] - held[first]))
    if not rows:
        return np.linalg.solve(a, b), True
    c = np.array(rows)
    r = len(rows)
    kkt = np.zeros((6 + r, 6 + r))
    kkt[:6, :6], kkt[:6, 6:], kkt[6:, :6] = a, -c.T, c
    solution = np.linalg.solve(kkt, np.concatenate([b, rhs]))
    # the floor's force on each touching point, up (the multipliers of its depth rows): it pushes
    return solution[:6], bool(np.all(solution[6:6 + len(held)] >= 0))
