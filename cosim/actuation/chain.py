"""The six actuators on one chain (``filter.real_trajectory: chain``): the joint-interface FMUs
stepped together against the chain's linearised dynamics (``model/chain.py``), both feet's heels
and toes on the floor only while the floor pushes them.

Where ``real.py`` runs each joint alone on Eq 12's one-joint load, here the joints share one
mass matrix with the whole body: a joint that gives under its load moves its neighbours' loads,
and in double support the two feet close the chain.  Each communication step: every FMU's
torque τ0 with its ∂τ/∂θ and ∂τ/∂ω at the chain's state, the FMUs stepped, their torques' drift
over the step read (the master's linearly implicit coupling, ``plant/coupling.py``, as
``real._coupled`` does), then the chain integrated in substeps by the trapezoidal rule with the
torques linear in the new state, solved with the contacts as equality constraints (a KKT
system).  (Implicit Euler there left the chain's margins dependent on the substep:
docs/judges.md, "The chain".)

**Loads.** The chain moves under its actuators, gravity and the floor alone; the floor's forces
are the contact's own (the KKT multipliers).  The chain's matrices, gravity and sole points are
its own state's, taken afresh at each communication step.  (Linearised as errors about the pattern, with the
sizing's sustained torques and the floor forces they imply as the reference, the chain had
carried whatever those torques differ from its own dynamics of the pattern as a load; smoothed
over each contact change, they lifted the rear foot early; and with the matrices taken about the
pattern, its base on a swing foot, a lagging swing leg's error went into the stance foot's lever
and tipped the robot over a toe that the plant's robot stood on: docs/judges.md, "The chain".)

**Contact.** Each foot's heel and toe are unilateral points: a point at or under the floor
touches it, held where it touched (it does not slide while the foot's other point holds; a foot
slides only while the other one holds and sticking would need the floor to pull); a touching
point lets go when the floor would have to pull it.  The set is chosen per substep among the
sixteen (both, heel, toe or none, per foot): the one the feet are in first, then the others, the
first in which every touching point is pushed and no free point goes further into the floor.  A
point's depth is driven back to the floor at ``DEPTH_RATE`` (a Baumgarte term).  The points are
taken from the chain's pose at each communication point and carried through its substeps by
their Jacobian there.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.interpolate import CubicSpline

from ..fmi.instance import FmuInstance, FmuRunError
from ..model.body import JOINTS, LEGS
from ..model.chain import BASE, COORDINATES, chain_matrices, chain_pose, point_rows
from ..model.motion import FLAT, HEEL, SWING, TOE
from .real import SUBSTEP, warmup_seconds
from .spec import PREVIEW_ROLES, ActuatorSpec

CHAIN_STEP = 5e-4  # s: the chain's substep within a communication step (its margins converged: docs/judges.md, "The chain")
# rad: a pitch or joint this far from the pattern's has fallen (the verdict's tilt limit is under a
# tenth of it)
LEFT = 1.0
DEPTH_RATE = 100.0  # 1/s: a touching point's depth (and slide) is driven back at this rate, over 10 ms
ENDS = ("heel", "toe")
FOOT_SETS = (("heel", "toe"), ("heel",), ("toe",), ())
CONTACT_SETS = tuple(product(FOOT_SETS, FOOT_SETS))  # (right, left); each foot's ends in ENDS' order
# which feet stick, in the order tried: both, then one sliding while the other holds
STICKING = ({"r": True, "l": True}, {"r": True, "l": False}, {"r": False, "l": True})
_CODE = {frozenset(("heel", "toe")): FLAT, frozenset(("heel",)): HEEL, frozenset(("toe",)): TOE, frozenset(): SWING}
_NQ = len(COORDINATES)


@dataclass(frozen=True)
class ChainRun:
    """The chain's real motion at the pattern's samples."""

    joints: dict[str, np.ndarray]   # rad: the real joint angles
    base: np.ndarray                # (3, n): the right ankle's x, y (m) and the right foot's pitch (rad)
    contact: dict[str, np.ndarray]  # per leg and sample: the foot's contact code (motion.SWING/TOE/HEEL/FLAT)
    torque: dict[str, np.ndarray]   # N m: each actuator's torque
    rate: dict[str, np.ndarray]     # rad/s: each joint's rate
    normal: dict[str, np.ndarray]   # N: the floor's normal force on each foot (its contact's multipliers)
    left_at: float | None           # s: where the chain fell (a radian from the pattern: LEFT), or None


def chain_run(body, specs: dict[str, ActuatorSpec], sized: dict[str, dict[str, float]], time: np.ndarray,
              columns: dict[str, np.ndarray], sustained: dict[str, np.ndarray], step: float,
              warmup: float) -> ChainRun:
    """The six actuators ``specs`` (with the sizing's start values ``sized``) driving the chain
    through the pattern (its ``time`` and trace ``columns``; the sizing's ``sustained`` torques
    for a drive that previews its load), at communication step ``step``."""
    t_comm = np.arange(0.0, time[-1] + step / 2, step)
    substeps = max(1, int(np.ceil(step / CHAIN_STEP - 1e-9)))
    dt = step / substeps
    planned = np.stack([np.interp(t_comm, time, columns[c]) for c in COORDINATES])  # (9, n_comm)
    instances = [_instance(specs[j], sized.get(j, {}), step) for j in JOINTS]
    previews = [[r for r in specs[j].roles if r in PREVIEW_ROLES] for j in JOINTS]
    ahead = [_previews(specs[j], sized.get(j, {}), time, columns[j], sustained[j], t_comm) for j in JOINTS]
    z, w = planned[:, 0].copy(), np.zeros(_NQ)
    start = chain_pose(body, z[:, None]).points[:, 0]
    # from rest: both feet flat on the floor, every point touching where it stands
    touching = {leg: {end: start[point_rows(leg, end)[0]] for end in ENDS
                      if start[point_rows(leg, end)[1]] <= 1e-9} for leg in LEGS}
    n_comm = len(t_comm)
    out_z, out_w, out_tau = np.zeros((n_comm, _NQ)), np.zeros((n_comm, _NQ)), np.zeros((n_comm, 6))
    out_code = {leg: np.zeros(n_comm) for leg in LEGS}
    out_normal = {leg: np.zeros(n_comm) for leg in LEGS}
    try:
        for c, inst in enumerate(instances):  # held in the start pose first, as the plant's fixture holds it
            q0 = planned[3 + c, 0]
            inst.input_values[:] = [q0, q0, 0.0][:_n(specs[JOINTS[c]])] + [ahead[c][1][r] for r in previews[c]]
            inst.reset()
            lag = specs[JOINTS[c]].interface.has("time_constant", "calculatedParameter")
            held = warmup_seconds(warmup, float(inst.outputs()[1]) if lag else 0.0)
            if held > 0:
                inst.step_held(int(round(held / step)), step, what="the warm-up")
        ref = np.stack([np.interp(t_comm, time, columns[j]) for j in JOINTS], axis=1)
        left_at = None
        for k in range(n_comm):
            off = np.abs(z[2:] - planned[2:, k])  # the pitches' and joints' errors
            if left_at is None and not (np.all(np.isfinite(z)) and np.all(off < LEFT)):
                left_at = float(t_comm[k])  # fallen: the linear model no longer describes it
            if left_at is not None:  # the rest of the walk held at the last state it described
                out_z[k], out_w[k], out_tau[k] = out_z[k - 1], 0.0, out_tau[k - 1]
                for leg in LEGS:
                    out_code[leg][k], out_normal[leg][k] = out_code[leg][k - 1], out_normal[leg][k - 1]
                continue
            out_z[k], out_w[k] = z, w
            for leg in LEGS:
                out_code[leg][k] = _CODE[frozenset(touching[leg])]
            # the chain's matrices and its sole points at its own state, the step's start: taken about
            # the pattern instead, they put a swing leg's error into the stance foot's lever
            m, z_k = chain_matrices(body, z[:, None]), z.copy()
            mass, stiffness, gravity, jac, points = m.mass[0], m.stiffness[0], m.gravity[0], m.jacobian[0], m.points[0]
            tau0, dq, dw = np.zeros(6), np.zeros(6), np.zeros(6)
            for c, inst in enumerate(instances):
                nin = _n(specs[JOINTS[c]])
                inst.input_values[:nin] = [ref[k, c], z[3 + c], w[3 + c]][:nin]
                for i, r in enumerate(previews[c], start=nin):
                    inst.input_values[i] = ahead[c][0][r][k]
                inst.set_inputs()
                tau0[c] = float(inst.outputs()[0])
                dq[c] = inst.derivative(0, 1)
                dw[c] = inst.derivative(0, 2) if nin == 3 else 0.0
                _finite(specs[JOINTS[c]], (tau0[c], dq[c], dw[c]), float(t_comm[k]))
            out_tau[k] = tau0
            q0, w0 = z[3:].copy(), w[3:].copy()
            drift = np.zeros(6)
            for c, inst in enumerate(instances):
                inst.step(step, push_inputs=False)
                drift[c] = (inst.output(0) - tau0[c]) / step  # the FMU stepped first: its states' share
                _finite(specs[JOINTS[c]], (drift[c],), float(t_comm[k] + step))
            give = np.diag(np.concatenate([np.zeros(3), dq]))
            damp = np.diag(np.concatenate([np.zeros(3), dw]))
            for i in range(1, substeps + 1):
                here = points + jac @ (z - z_k)
                # the trapezoidal rule: A w⁺ = b (+ the contacts' forces), the forces at the substep's
                # midpoint z + dt (w + w⁺)/4, linear in w⁺; second order, and it does not damp the
                # chain's fast modes (a foot about its ankle) as implicit Euler's ω dt / 2 did
                a = mass / dt - dt / 4 * give - damp / 2 + dt / 4 * stiffness
                middle = z + dt / 4 * w
                actuators = np.zeros(_NQ)
                actuators[3:] = tau0 + drift * (i - 0.5) * dt + dq * (middle[3:] - q0) + dw * (w[3:] / 2 - w0)
                b = mass @ w / dt + actuators - gravity - stiffness @ (middle - z_k)
                before = w
                touching, w, normal = _contact(a, b, jac, here, touching, dt)
                if i == 1:  # what the floor pushes each foot with, from the step's start
                    for leg in LEGS:
                        out_normal[leg][k] = normal[leg]
                z = z + dt / 2 * (before + w)
    finally:
        for inst in instances:
            inst.close()
    k = np.clip(np.searchsorted(t_comm, time, side="right") - 1, 0, n_comm - 1)
    spline = (lambda series: CubicSpline(t_comm, series)(time))
    return ChainRun({j: spline(out_z[:, 3 + c]) for c, j in enumerate(JOINTS)},
                    np.stack([spline(out_z[:, i]) for i in range(len(BASE))]),
                    {leg: out_code[leg][k].astype(int) for leg in LEGS},
                    {j: np.interp(time, t_comm, out_tau[:, c]) for c, j in enumerate(JOINTS)},
                    {j: np.interp(time, t_comm, out_w[:, 3 + c]) for c, j in enumerate(JOINTS)},
                    {leg: out_normal[leg][k] for leg in LEGS}, left_at)


def _finite(spec: ActuatorSpec, values: tuple[float, ...], t: float) -> None:
    """A NaN or an infinity from an FMU is that FMU's error, named, not a chain that falls."""
    bad = [v for v in values if not np.isfinite(v)]
    if bad:
        raise FmuRunError(f"{spec.fmu} (instance chain): the torque of {spec.joint} or its derivative is not "
                          f"finite ({bad[0]}) at t = {t:.6g} s")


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


def _contact(a: np.ndarray, b: np.ndarray, jac: np.ndarray, here: np.ndarray,
             touching: dict[str, dict[str, float]], dt: float) -> tuple[dict[str, dict[str, float]], np.ndarray, dict]:
    """The feet's contact sets for one substep, the chain's new rates under them and the floor's
    normal force on each foot (N)."""
    now = (tuple(touching["r"]), tuple(touching["l"]))  # held in ENDS' order, as CONTACT_SETS are
    sets = [now] + [c for c in CONTACT_SETS if c != now]
    # sticking first: a foot slides only where no set holds it still, and only while the other holds
    for stick in STICKING:
        for chosen in sets:
            if not all(stick.values()) and not all(chosen):
                continue
            held = {leg: {end: touching[leg].get(end, here[point_rows(leg, end)[0]]) for end in ends}
                    for leg, ends in zip(LEGS, chosen)}
            rate, pushed, normal = _solve(a, b, jac, here, held, stick)
            # a free point may not go further into the floor (0.1 µm: the solve's round-off)
            deeper = any(here[y] + dt * (jac[y] @ rate) < min(0.0, here[y]) - 1e-7
                         for leg in LEGS for end in ENDS if end not in held[leg]
                         for y in [point_rows(leg, end)[1]])
            if pushed and not deeper:
                return held, rate, normal
    held = {leg: {end: touching[leg].get(end, here[point_rows(leg, end)[0]]) for end in ENDS} for leg in LEGS}
    rate, _, normal = _solve(a, b, jac, here, held, STICKING[0])  # none consistent: every point holds
    return held, rate, normal


def _solve(a, b, jac, here, held: dict[str, dict[str, float]],
           stick: dict[str, bool]) -> tuple[np.ndarray, bool, dict[str, float]]:
    """The new rates with the ``held`` points on the floor (each sticking foot's first point also
    held in x), and whether the floor pushes every one of them."""
    rows, rhs = [], []
    for leg in LEGS:  # each touching point's depth back to the floor
        for end in held[leg]:
            y = point_rows(leg, end)[1]
            rows.append(jac[y])
            rhs.append(-DEPTH_RATE * here[y])
    pushing = len(rows)
    for leg in LEGS:  # and a sticking foot held where it touched
        first = next(iter(held[leg]), None)
        if stick[leg] and first is not None:
            x = point_rows(leg, first)[0]
            rows.append(jac[x])
            rhs.append(-DEPTH_RATE * (here[x] - held[leg][first]))
    if not rows:
        return np.linalg.solve(a, b), True, {leg: 0.0 for leg in LEGS}
    c = np.array(rows)
    r = len(rows)
    kkt = np.zeros((_NQ + r, _NQ + r))
    kkt[:_NQ, :_NQ], kkt[:_NQ, _NQ:], kkt[_NQ:, :_NQ] = a, -c.T, c
    try:
        solution = np.linalg.solve(kkt, np.concatenate([b, rhs]))
    except np.linalg.LinAlgError:  # the points' rows dependent (a foot's two points on one line of the chain)
        solution = np.linalg.lstsq(kkt, np.concatenate([b, rhs]), rcond=None)[0]
    # the floor's force on each touching point, up (the multipliers of its depth rows): it pushes
    up = solution[_NQ:_NQ + pushing]
    feet = [leg for leg in LEGS for _ in held[leg]]
    normal = {leg: float(sum(f for f, on in zip(up, feet) if on == leg)) for leg in LEGS}
    return solution[:_NQ], bool(np.all(up >= 0)), normal
