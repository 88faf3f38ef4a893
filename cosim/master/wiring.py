"""The wiring of the co-simulation, declared once before it runs: which FMU instance serves
which joints, which of its inputs takes which signal, and which output is whose torque."""

from __future__ import annotations

from dataclasses import dataclass

from ..actuation.spec import ActuatorSpec, instance_groups
from ..fmi.fmu import FmuError
from ..fmi.instance import FmuInstance
from ..model.body import JOINTS


@dataclass
class Actuator:
    """One FMU instance and the joints it drives (usually one)."""

    instance: FmuInstance
    joints: list[int]                  # indices into JOINTS
    input_roles: list[tuple[int, str]]  # per FMU input: (joint index, role)
    tau_slots: list[int]               # per joint: index of its tau among the instance's outputs
    record_names: list[str]            # trace column of each output: "<instance>.<variable>"
    previews: list[float]              # per joint: how far ahead its preview input looks, s (0: none)


def build_actuators(specs: dict[str, ActuatorSpec], parameters: dict[str, dict[str, float]] | None = None,
                    max_step: float = 1e-3) -> list[Actuator]:
    """FMU instances for the actuator specs (already checked against each modelDescription), with
    the computed start values ``parameters`` (the sizing) where the FMU has them."""
    parameters = parameters or {}
    actuators = []
    for name, group in instance_groups(specs).items():
        interface = group[0].interface
        inputs, roles = [], []
        for spec in group:
            for role in spec.roles:
                inputs.append(spec.variables[role])
                roles.append((JOINTS.index(spec.joint), role))
        outputs = interface.recorded()
        taus = [outputs.index(spec.variables["tau"]) for spec in group]
        start = {}
        settable = set(interface.names("parameter"))
        if group[0].kind == "cs" and "cs_max_step" in settable:
            # our FMUs' converged default substep is 0.1 ms; in lockstep the master's physics step
            # (at most 1 ms) bounds the error instead, so one substep per communication step
            start["cs_max_step"] = max_step
        for spec in group:
            # computed parameters (the sizing) go to the FMUs that have them; the scenario's own
            # parameters must all exist (FmuInstance reports any that does not)
            start.update({k: v for k, v in parameters.get(spec.joint, {}).items() if k in settable})
            start.update(spec.parameters)
        instance = FmuInstance(interface, name, inputs, outputs, start, kind=group[0].kind, max_step=max_step)
        actuators.append(Actuator(instance=instance, joints=[JOINTS.index(s.joint) for s in group], input_roles=roles,
                                  tau_slots=taus, record_names=[f"{name}.{o}" for o in outputs],
                                  previews=[spec.preview_time(parameters.get(spec.joint, {})) for spec in group]))
    return actuators


def communication_ratio(time_step: float, communication_step: float) -> int:
    ratio = communication_step / time_step
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise FmuError(f"plant.communication_step {communication_step} s must be an integer multiple of "
                       f"plant.time_step {time_step} s")
    return int(round(ratio))
