"""How the plant's joints are driven over each physics step, kept apart from the stepping.

* ``FmuDrive``: the actuator FMUs.  At a communication point t every instance gets theta_ref(t)
  of the pattern and the plant's theta(t), omega(t); its outputs tau(t) are read (direct
  feed-through is allowed) and, over [t, t + H) while the plant takes m physics steps
  (H = m h), either held on the joints (explicit coupling) or linearised in each joint's angle
  and rate and solved at the end of every physics step (implicit, ``plant/coupling.py``); the
  instances step to t + H.
* ``IdealTracking``: no FMUs; PyBullet's position control follows the pattern, and the torques
  it applies are the joint torques the pattern needs (the paper's Fig 6).

Manipulators override what the FMUs see, like libcosim's: ``WarmupFixture`` holds the robot in
its start pose while the drives warm the wires, before the walk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..actuation.real import WARMUP_SETTLE, warmup_seconds
from ..actuation.spec import PREVIEW_ROLES, SIGNALS
from ..fmi.batch import InstanceBatch
from ..fmi.instance import FmuRunError
from ..model.body import JOINTS
from ..plant.coupling import LinearTorque
from .reference import Reference
from .wiring import Actuator


@dataclass(frozen=True)
class Command:
    """What the plant receives for one physics step: torques, or position and rate targets."""

    torque: np.ndarray | None = None
    position: np.ndarray | None = None
    velocity: np.ndarray | None = None
    linear: LinearTorque | None = None


class IdealTracking:
    actuators: tuple[Actuator, ...] = ()  # no FMUs: PyBullet's position control tracks

    def __init__(self, reference: Reference):
        self.reference = reference
        self.torque = np.zeros(len(JOINTS))

    def reset(self, time_step: float) -> None: ...

    def command(self, k: int, state) -> Command:
        return Command(position=self.reference.q[k + 1], velocity=self.reference.qd[k + 1])

    def close(self) -> None: ...


class FmuDrive:
    """``coupling``: "implicit" (each torque linearised in its joint's angle and rate at the
    communication point and solved with the plant at the end of each physics step,
    ``plant/coupling.py``) or "explicit" (the torque held over the communication step)."""

    def __init__(self, reference: Reference, actuators: list[Actuator], communication_ratio: int = 1,
                 coupling: str = "implicit"):
        if communication_ratio < 1:
            raise ValueError("the communication step must be a positive multiple of the physics step")
        if coupling not in ("implicit", "explicit"):
            raise ValueError(f"coupling must be implicit or explicit, not {coupling!r}")
        self.reference = reference
        self.actuators = actuators
        self.ratio = int(communication_ratio)
        self.implicit = coupling == "implicit"
        self.torque = np.zeros(len(JOINTS))
        n = len(JOINTS)
        self.linear = LinearTorque(self.torque, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), rate=np.zeros(n))
        self._command = Command(linear=self.linear) if self.implicit else Command(torque=self.torque)
        self._batch: InstanceBatch | None = None  # made by reset, once the instances exist
        # per actuator and joint: the instance's inputs that carry its angle and rate
        self._probes = [[(joint, slot, a.input_roles.index((joint, "theta")),
                          a.input_roles.index((joint, "omega")) if (joint, "omega") in a.input_roles else -1)
                         for joint, slot in zip(a.joints, a.tau_slots)] for a in actuators]  # -1: omega unmapped
        # per actuator: where each FMU input comes from in the (role, joint) signal table, and
        # which outputs are whose torque -- fancy-index arrays, so a communication point is a few
        # numpy operations per instance
        self._signals = np.zeros((len(SIGNALS), len(JOINTS)))
        self._previews = np.zeros(len(JOINTS))
        for a in actuators:
            self._previews[a.joints] = a.previews
        # whether any instance reads a preview signal (the rows after the joint interface's)
        self._previewed = any(role in PREVIEW_ROLES for a in actuators for _, role in a.input_roles)
        self._wiring = [(a.instance,
                         np.array([SIGNALS.index(r) * len(JOINTS) + j for j, r in a.input_roles], dtype=np.intp),
                         list(zip(a.joints, a.tau_slots))) for a in actuators]

    def reset(self, time_step: float) -> None:
        """Initialise the instances with the robot in its start pose (a delay's history, say,
        starts from it), at rest."""
        self.h = time_step * self.ratio  # the communication step
        # per joint, the reference sample its preview input reads, as an offset in physics steps
        self._ahead = np.rint(self._previews / time_step).astype(np.intp)
        self._columns = np.arange(len(JOINTS))
        self._start_pose_inputs()
        for instance, _, _ in self._wiring:
            instance.reset(0.0)
        # the same calls as exchange's loop below, made from C in one call (fmi/batch.py), where
        # the extension is compiled and serves every instance
        self._batch = InstanceBatch.for_instances(
            [w[0] for w in self._wiring], [w[1] for w in self._wiring], self._probes,
            self._signals, self.torque, self.linear.stiffness, self.linear.damping, self.linear.rate,
            linearise=self.implicit)

    def _start_pose_inputs(self) -> None:
        """Every instance's inputs for the robot in its start pose at rest, the previews the
        start's (the reference and the torque the pattern needs there, not a preview time on: a
        held steady state has no future to lead, and a drive tuned to a later load would be
        released with a torque the start pose does not need)."""
        q0, tau = self.reference.q[0], self.reference.tau
        self._signals[0], self._signals[1], self._signals[2], self._signals[3] = q0, q0, 0.0, q0
        self._signals[4] = 0.0 if tau is None else tau[0]
        flat = self._signals.ravel()
        for instance, sources, _ in self._wiring:
            flat.take(sources, out=instance.input_values)

    @property
    def batched(self) -> bool:
        """Whether the exchange runs from C (``fmi/batch.py``); made by ``reset``."""
        return self._batch is not None

    def longest_time_constant(self) -> float:
        """The longest ``time_constant`` (Eq 17) an actuator reports, 0 if none does."""
        longest = 0.0
        for a in self.actuators:
            for name, value in zip(a.record_names, a.instance.outputs()):
                if name.endswith(".time_constant"):
                    longest = max(longest, float(value))
        return longest

    def _rows(self, k: int) -> np.ndarray:
        """The reference sample each joint's previews read at physics step k (the pattern's last
        sample once the preview runs past its end)."""
        return np.minimum(k + self._ahead, len(self.reference.q) - 1)

    def exchange(self, q_ref: np.ndarray, q: np.ndarray, qd: np.ndarray, h: float, linearise: bool = True,
                 q_ahead: np.ndarray | None = None, tau_ahead: np.ndarray | None = None) -> None:
        """One communication point: inputs in, outputs out (held), step the instances by h;
        with the implicit coupling (and ``linearise``) each torque's K and D too, and, read after
        the step, its drift over the step at the held inputs (τ̇, ``plant/coupling.py``).  The
        previews default to the present reference and the start's torque."""
        signals = self._signals
        if self._previewed:  # (no instance reads the preview rows otherwise)
            signals[3] = q_ref if q_ahead is None else q_ahead
            if tau_ahead is not None:
                signals[4] = tau_ahead
        torque, linear = self.torque, self.linear
        linearise = self.implicit and linearise
        if self._batch is not None:  # the rows in SIGNALS order copied and each torque checked in C
            finite = self._batch.exchange(h, linearise, (q_ref, q, qd))
        else:
            signals[0], signals[1], signals[2] = q_ref, q, qd
            self._exchange_each(h, linearise)
            finite = bool(np.isfinite(torque).all())
        if not finite:  # one check per point, for every instance
            joint = int(np.flatnonzero(~np.isfinite(torque))[0])
            a = next(a for a in self.actuators if joint in a.joints)
            raise FmuRunError(f"{a.instance.interface.path} (instance {a.instance.name}): the torque of "
                              f"{JOINTS[joint]} is not finite ({torque[joint]}) at t = {a.instance.time - h:.6g} s")
        if self.implicit:
            linear.theta0[:], linear.omega0[:] = q, qd
            linear.point += 1

    def _exchange_each(self, h: float, linearise: bool) -> None:
        """The communication point instance by instance, from Python (what the batch does in C);
        ``linearise``: the implicit coupling's K, D and τ̇ too."""
        flat = self._signals.ravel()
        torque, linear = self.torque, self.linear
        for (instance, sources, pairs), probes in zip(self._wiring, self._probes):
            flat.take(sources, out=instance.input_values)
            instance.set_inputs()
            out = instance.outputs()
            for joint, slot in pairs:
                torque[joint] = out[slot]
            if linearise:  # each joint's own stiffness and damping (no cross terms)
                for joint, slot, theta_in, omega_in in probes:
                    linear.stiffness[joint] = instance.derivative(slot, theta_in)
                    linear.damping[joint] = instance.derivative(slot, omega_in) if omega_in >= 0 else 0.0
            instance.step(h, push_inputs=False)
            if linearise:  # the FMU stepped first: how its states moved the torque
                for joint, slot in pairs:
                    linear.rate[joint] = (instance.output(slot) - torque[joint]) / h

    def hold(self, steps: int) -> None:
        """The fixture's experiment: every instance sees the start pose at rest (the previews the
        start's) for ``steps`` communication steps, held (``FmuInstance.step_held``: one step
        where the FMU can take it, without 2 s x 1 kHz round trips through Python)."""
        if steps <= 0:
            return
        self._start_pose_inputs()
        for instance, _, _ in self._wiring:
            instance.step_held(steps, self.h, what="the warm-up")
            if not np.isfinite(instance.outputs()).all():
                raise FmuRunError(f"{instance.interface.path} (instance {instance.name}): outputs not finite after "
                                  f"the warm-up, at t = {instance.time:.6g} s")

    def command(self, k: int, state) -> Command:
        if k % self.ratio == 0:
            if self._previewed:
                rows = self._rows(k)
                tau = self.reference.tau
                self.exchange(self.reference.q[k], state.q, state.qd, self.h, q_ahead=self.reference.q[rows, self._columns],
                              tau_ahead=None if tau is None else tau[rows, self._columns])
            else:  # no instance reads a preview: skip looking ahead (the signals keep their start values)
                self.exchange(self.reference.q[k], state.q, state.qd, self.h)
        return self._command

    def close(self) -> None:
        for a in self.actuators:
            a.instance.close()


@dataclass(frozen=True)
class WarmupFixture:
    """The experiment's fixture: the robot held in its start pose while the drives warm the
    wires (the FMUs see the start pose at rest), for ``seconds`` or, if longer, ``settle``
    times the longest time constant an actuator reports (a lag then starts within e^-5 of the
    pose instead of from its own start value)."""

    seconds: float
    settle: float = WARMUP_SETTLE

    def apply(self, drive) -> None:
        if not isinstance(drive, FmuDrive):
            return
        drive.hold(int(round(warmup_seconds(self.seconds, drive.longest_time_constant(), self.settle) / drive.h)))
