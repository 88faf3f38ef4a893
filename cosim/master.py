"""The co-simulation master: the PyBullet biped and the actuator FMUs in lockstep.

Like libcosim, the master separates the *algorithm* that steps the simulators from the
*observers* that record: observers are called after every physics step with the step index and
read what they want (plant state, FMU outputs) on the steps they sample; they cannot change the
run.  The algorithm:

* fixed physics step h; FMU communication step H = m·h (m a positive integer: multi-rate);
* at a communication point t: every actuator instance gets theta_ref(t) of the pattern and the
  plant's theta(t), omega(t); its outputs tau(t) are read (direct feed-through is allowed) and
  held on the joints for [t, t + H) while the plant takes m steps; the instances step to t + H;
* ideal tracking: no FMUs; PyBullet's position control follows the pattern, and the torques it
  applies are the joint torques the pattern needs (the paper's Fig 6).

A fall ends the run cleanly (status and time); an FMU error ends it with the FMU's message.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import SEGMENT_NAMES
from .fmu import FmuError, open_fmu
from .instance import FmuInstance, FmuRunError
from .plant.biped import JOINTS, BipedPlant, PlantState

ROLES = ("theta_ref", "theta", "omega")


# ---------------------------------------------------------------- the reference

@dataclass(frozen=True)
class Reference:
    """The pattern's joint angles and rates, sampled on the physics grid."""

    time: np.ndarray       # (n,)
    q: np.ndarray          # (n, 6) in JOINTS order
    qd: np.ndarray         # (n, 6)
    base: np.ndarray       # (n, 3) hip x, hip y, trunk pitch
    base_rate: np.ndarray  # (n, 3)

    @classmethod
    def from_pattern(cls, pattern, time_step: float) -> "Reference":
        t_pattern = pattern.time
        steps = int(round(t_pattern[-1] / time_step))
        t = np.arange(steps + 1) * time_step
        cols = pattern.columns
        q = np.stack([np.interp(t, t_pattern, cols[j]) for j in JOINTS], axis=1)
        base = np.stack([np.interp(t, t_pattern, cols["hip_x"]), np.interp(t, t_pattern, cols["hip_y"]),
                         np.zeros_like(t)], axis=1)
        return cls(time=t, q=q, qd=np.gradient(q, time_step, axis=0), base=base,
                   base_rate=np.gradient(base, time_step, axis=0))


# ---------------------------------------------------------------- actuators

@dataclass
class Actuator:
    """One FMU instance and the joints it drives (usually one)."""

    instance: FmuInstance
    joints: list[int]                  # indices into JOINTS
    input_roles: list[tuple[int, str]]  # per FMU input: (joint index, role)
    tau_slots: list[int]               # per joint: index of its tau among the instance's outputs
    record_names: list[str]            # trace column of each output: "<instance>.<variable>"


def build_actuators(entries: dict[str, dict], parameters: dict[str, dict[str, float]] | None = None,
                    max_step: float = 1e-3) -> list[Actuator]:
    """FMU instances for the scenario's ``actuators`` section, checked against each
    modelDescription before anything steps (errors name the FMU, the joint and the variable)."""
    parameters = parameters or {}
    groups: dict[str, list[str]] = {}
    for joint in JOINTS:
        name = entries[joint].get("instance") or joint
        groups.setdefault(name, []).append(joint)
    actuators = []
    for name, joints in groups.items():
        first = entries[joints[0]]
        for j in joints[1:]:
            if entries[j]["fmu"] != first["fmu"] or entries[j]["kind"] != first["kind"]:
                raise FmuError(f"actuators.{j}: shares instance '{name}' with {joints[0]} but names another FMU or kind")
        interface = open_fmu(first["fmu"])
        inputs, roles, taus = [], [], []
        for joint in joints:
            variables = entries[joint]["variables"]
            for role in ROLES:
                var = variables[role]
                interface.variable(var, ("input",), f"{role} of joint {joint}, actuators.{joint}.variables.{role}")
                if var in inputs:
                    raise FmuError(f"{interface.path}: variable '{var}' is mapped twice (actuators.{joint}.variables.{role})")
                inputs.append(var)
                roles.append((JOINTS.index(joint), role))
            interface.variable(variables["tau"], ("output",), f"tau of joint {joint}, actuators.{joint}.variables.tau")
        outputs = interface.names("output")
        for joint in joints:
            taus.append(outputs.index(entries[joint]["variables"]["tau"]))
        start = {}
        settable = set(interface.names("parameter"))
        for joint in joints:
            # computed parameters (the sizing) go to the FMUs that have them; the scenario's own
            # parameters must all exist (FmuInstance reports any that does not)
            start.update({k: v for k, v in parameters.get(joint, {}).items() if k in settable})
            start.update(entries[joint].get("parameters") or {})
        instance = FmuInstance(interface, name, inputs, outputs, start, kind=entries[joints[0]]["kind"],
                               max_step=max_step)
        actuators.append(Actuator(instance=instance, joints=[JOINTS.index(j) for j in joints], input_roles=roles,
                                  tau_slots=taus, record_names=[f"{name}.{o}" for o in outputs]))
    return actuators


# ---------------------------------------------------------------- observers

class Observer:
    """Reads the run; never changes it."""

    def start(self, master: "Master") -> None: ...
    def observe(self, step: int, state: PlantState, master: "Master") -> None: ...
    def finish(self, master: "Master") -> None: ...


class TraceRecorder(Observer):
    """Every ``every``-th physics step: reference, plant, torques, FMU outputs, contact."""

    def __init__(self, every: int):
        self.every = max(1, int(every))
        self.rows: list[np.ndarray] = []
        self.names: list[str] = []

    def start(self, master):
        self.names = (["time"] + [f"{j}_ref" for j in JOINTS] + list(JOINTS) + [f"{j}_rate" for j in JOINTS]
                      + [f"tau_{j}" for j in JOINTS] + ["base_x", "base_y", "trunk_pitch"]
                      + [n for a in master.actuators for n in a.record_names]
                      + ["contact_r_fx", "contact_r_fy", "contact_l_fx", "contact_l_fy", "zmp_cop_x"]
                      + [f"{s}_{c}" for s in SEGMENT_NAMES for c in ("x", "y")]  # BipedPlant.segment_coms order
                      + ["fallen"])

    def observe(self, step, state, master):
        if step % self.every:
            return
        forces, cop = master.plant.contact()
        outputs = [a.instance.output_values for a in master.actuators]
        row = np.concatenate([[state.time], master.reference.q[step], state.q, state.qd, state.applied_torque,
                              state.base, *outputs, forces.ravel(), [cop], master.plant.segment_coms().ravel(),
                              [0.0 if state.status == "ok" else 1.0]])
        self.rows.append(row)

    def table(self) -> dict[str, np.ndarray]:
        data = np.array(self.rows) if self.rows else np.zeros((0, len(self.names)))
        return {name: data[:, i] for i, name in enumerate(self.names)}


class TorqueRecorder(Observer):
    """The joint torques of every physics step (all the filter needs of an ideal-tracking run)."""

    def __init__(self):
        self.rows: list[np.ndarray] = []

    def observe(self, step, state, master):
        self.rows.append(state.applied_torque)

    def torques(self) -> np.ndarray:
        return np.array(self.rows)


class FrameRecorder(Observer):
    """Off-screen frames of the walk for an animated GIF."""

    def __init__(self, every: int, width: int = 400, height: int = 260):
        self.every, self.width, self.height = max(1, int(every)), width, height
        self.frames: list[np.ndarray] = []

    def observe(self, step, state, master):
        if step % self.every == 0:
            self.frames.append(master.plant.render(self.width, self.height, target_x=float(state.base[0])))


# ---------------------------------------------------------------- the algorithm

@dataclass
class RunResult:
    status: str        # "ok", "fallen: ...", "fmu error: ..."
    time: float        # simulated time reached, s
    steps: int

    @property
    def completed(self) -> bool:
        return self.status == "ok"


class Master:
    def __init__(self, plant: BipedPlant, reference: Reference, actuators: list[Actuator] | None,
                 communication_ratio: int = 1, observers: list[Observer] | None = None, warmup: float = 0.0):
        if communication_ratio < 1:
            raise ValueError("the communication step must be a positive multiple of the physics step")
        self.plant = plant
        self.reference = reference
        self.actuators = actuators or []
        self.ratio = int(communication_ratio)
        self.observers = observers or []
        self.warmup = warmup
        self.torque = np.zeros(len(JOINTS))
        # per actuator: where each FMU input comes from in the (role, joint) signal table, and
        # which outputs are whose torque -- fancy-index arrays, so a communication point is a few
        # numpy operations per instance
        self._signals = np.zeros((len(ROLES), len(JOINTS)))
        self._wiring = [(a.instance,
                         np.array([ROLES.index(r) * len(JOINTS) + j for j, r in a.input_roles], dtype=np.intp),
                         list(zip(a.joints, a.tau_slots))) for a in self.actuators]

    @property
    def ideal(self) -> bool:
        return not self.actuators

    def _exchange(self, q_ref: np.ndarray, q: np.ndarray, qd: np.ndarray, h: float) -> None:
        """One communication point: inputs in, outputs out (held), step the instances by h."""
        signals = self._signals
        signals[0], signals[1], signals[2] = q_ref, q, qd  # rows in ROLES order
        flat = signals.ravel()
        torque = self.torque
        for instance, sources, pairs in self._wiring:
            flat.take(sources, out=instance.input_values)
            instance.set_inputs()
            out = instance.outputs()
            for joint, slot in pairs:
                torque[joint] = out[slot]
            instance.step(h, push_inputs=False)

    def run(self, steps: int | None = None) -> RunResult:
        ref, plant = self.reference, self.plant
        steps = len(ref.time) - 1 if steps is None else steps
        h = plant.settings.time_step
        state = plant.reset(ref.q[0], ref.qd[0], ref.base[0], ref.base_rate[0])
        try:
            for a in self.actuators:
                a.instance.reset(0.0)
            if self.actuators and self.warmup > 0:
                # the robot is held in its start pose while the drives warm the wires
                for _ in range(int(round(self.warmup / (h * self.ratio)))):
                    self._exchange(ref.q[0], ref.q[0], np.zeros(len(JOINTS)), h * self.ratio)
            for o in self.observers:
                o.start(self)
            for o in self.observers:
                o.observe(0, state, self)
            for k in range(steps):
                if self.ideal:
                    state = plant.step(position=ref.q[k + 1], velocity=ref.qd[k + 1])
                else:
                    if k % self.ratio == 0:
                        self._exchange(ref.q[k], state.q, state.qd, h * self.ratio)
                    state = plant.step(torque=self.torque)
                for o in self.observers:
                    o.observe(k + 1, state, self)
                if state.status != "ok":
                    return self._finish(RunResult(state.status, state.time, k + 1))
        except FmuRunError as exc:
            return self._finish(RunResult(f"fmu error: {exc}", plant.time, int(round(plant.time / h))))
        return self._finish(RunResult("ok", state.time, steps))

    def _finish(self, result: RunResult) -> RunResult:
        for o in self.observers:
            o.finish(self)
        return result

    def close(self) -> None:
        for a in self.actuators:
            a.instance.close()
        self.plant.close()


def communication_ratio(time_step: float, communication_step: float) -> int:
    ratio = communication_step / time_step
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise FmuError(f"plant.communication_step {communication_step} s must be an integer multiple of "
                       f"plant.time_step {time_step} s")
    return int(round(ratio))

