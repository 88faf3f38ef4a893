"""The scenario's ``actuators`` section, interpreted once into a typed spec per joint.

Everything that reads the section reads these specs: the master's wiring (FMU instances and
which variable plays which role), the sizing (which joints model a wire), the fast path's
real trajectory (the standalone model beside a joint-interface FMU).  Every mapping is checked
against the FMUs' modelDescriptions here, before anything is instantiated, and errors name the
FMU, the joint and the variable.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from ..fmi.fmu import FmuError, FmuInterface, open_fmu, start_values
from ..model.body import JOINTS

ROLES = ("theta_ref", "theta", "omega")  # the joint interface's inputs; its output is "tau"
# inputs wired only where the FMU has them: the pattern's angle and the torque it needs, the
# FMU's ``preview_time`` ahead (a drive that knows the pattern in advance starts early)
PREVIEW_ROLES = ("theta_ref_ahead", "tau_ref_ahead")
SIGNALS = ROLES + PREVIEW_ROLES  # every signal the master can send a joint-interface FMU
WORM_WIRES = ("wire_a", "wire_b")  # the wire components of SMAActuators.SelfLockingWormDrive
STANDALONE_ROLES = {"theta_ref": "input", "tau_load": "input", "theta": "output"}
# joint-interface models of modelica/ and the standalone model (theta_ref, tau_load -> theta)
# beside them that computes the same joint's real trajectory faster.  Not the lag's nor the
# delay's: their standalone models are the paper's idealisation, a joint that is exactly the lagged
# or delayed reference whatever its load, where the joint FMU the plant runs holds that angle with
# a position loop (K_p) that gives under the load; the fast path runs the joint FMU itself
STANDALONE_SIBLING = {"SMAActuators.SMAJointActuator": "SMAJointStandalone.fmu",
                      "SMAActuators.SMAWormJoint": "SMAWormStandalone.fmu"}


def preview_inputs(model: FmuInterface) -> list[str]:
    """The preview roles ``model`` has as inputs (by their own names), in PREVIEW_ROLES order."""
    return [r for r in PREVIEW_ROLES if model.variables.get(r) is not None and model.variables[r].causality == "input"]


@dataclass(frozen=True)
class ActuatorSpec:
    """What drives one joint."""

    joint: str
    interface: FmuInterface              # the joint-interface FMU (theta_ref, theta, omega -> tau)
    variables: Mapping[str, str]         # role (theta_ref, theta, omega, tau) -> FMU variable
    kind: str                            # "cs" or "me"
    instance: str                        # instance name; joints naming the same one share it
    parameters: Mapping[str, float]      # the scenario's start values (they win over the sizing)
    standalone: FmuInterface | None      # theta_ref, tau_load -> theta model for the fast path

    @property
    def fmu(self) -> Path:
        return self.interface.path

    @property
    def roles(self) -> tuple[str, ...]:
        """The inputs the master wires for this joint: ROLES (without omega if the scenario leaves
        it unmapped), and the previews the FMU has."""
        return tuple(r for r in SIGNALS if r in self.variables)  # SIGNALS: ROLES, then PREVIEW_ROLES

    def preview_time(self, sized: Mapping[str, float], model: FmuInterface | None = None) -> float:
        """How far ahead ``model``'s preview inputs look (its ``preview_time`` parameter after the
        sizing and the scenario), 0 if it has none."""
        model = model or self.interface
        if not preview_inputs(model):
            return 0.0
        start = model.variables.get("preview_time")
        value = self.real_parameters(sized, model).get("preview_time", start.start if start is not None else 0.0)
        return max(float(value or 0.0), 0.0)

    @property
    def wire_parameters(self) -> dict[str, float] | None:
        """The FMU's real parameter starts if it models an SMA wire (it has a wire diameter
        ``d``: the SMA joint, or the paper's lag, whose time constant Eq 17 takes from d; or wire
        components ``wire_a``, ``wire_b``: the worm-gear joint, given with wire_a's names)."""
        params = {n: float(v.start) for n, v in self.interface.variables.items()
                  if v.causality == "parameter" and v.start is not None and v.is_real}
        if "d" in params:
            return params
        if self.is_wire_pair:  # wire_a's data, and the pair's own
            first = WORM_WIRES[0] + "."
            return {**{k[len(first):]: v for k, v in params.items() if k.startswith(first)},
                    **{k: v for k, v in params.items() if "." not in k}}
        return None

    @property
    def is_wire_pair(self) -> bool:
        """Whether the FMU models a pair of wire components (``WORM_WIRES``: the worm-gear joint)."""
        return f"{WORM_WIRES[0]}.d" in self.interface.variables

    def real_parameters(self, sized: Mapping[str, float], model: FmuInterface) -> dict[str, float]:
        """Start values for ``model`` (this joint's FMU or its standalone sibling): the sizing's
        where the model has them, then the scenario's."""
        known = {n for n, v in model.variables.items() if v.causality == "parameter"}
        start = {k: v for k, v in sized.items() if k in known}
        start.update({k: v for k, v in self.parameters.items() if k in known})
        return start


def _standalone(joint: str, entry: dict, interface: FmuInterface) -> FmuInterface | None:
    if entry.get("standalone_fmu"):
        model = open_fmu(entry["standalone_fmu"])
    else:
        name = STANDALONE_SIBLING.get(interface.model_name)
        sibling = interface.path.with_name(name) if name else None
        if sibling is None or not sibling.is_file():
            return None
        model = open_fmu(sibling)
    for var, causality in STANDALONE_ROLES.items():
        model.variable(var, (causality,), f"standalone FMU of joint {joint}")
    return model


# the joint interface's units (SI), and the spellings of each that a modelDescription may use
UNITS = {"theta_ref": "rad", "theta": "rad", "omega": "rad/s", "tau": "N.m",
         "theta_ref_ahead": "rad", "tau_ref_ahead": "N.m"}
SPELLINGS = {"rad": {"rad", "radian", "radians"}, "rad/s": {"rad/s", "rad.s-1", "1/s", "s-1", "rad/sec"},
             "N.m": {"N.m", "N*m", "Nm", "N m", "N·m", "m.N", "J/rad"}}


def check_unit(interface: FmuInterface, joint: str, role: str, name: str) -> None:
    """A mapped variable must be in the interface's unit (or declare none): an FMU that takes its
    angle in degrees would be fed radians without a word otherwise."""
    declared = interface.variables[name].unit
    wanted = UNITS[role]
    if declared and declared not in SPELLINGS[wanted]:
        raise FmuError(f"{interface.path}: variable '{name}' (actuators.{joint}.variables.{role}) is in {declared}; "
                       f"the joint interface exchanges {wanted} (map a variable in {wanted}, or wrap the FMU)")


def actuator_spec(joint: str, entry: dict) -> ActuatorSpec:
    interface = open_fmu(entry["fmu"])
    variables = dict(entry["variables"])
    if variables.get("omega", "omega") is None:
        del variables["omega"]  # optional: an FMU that takes no joint rate (its torque's dtau/domega is 0)
    for role in ROLES:
        if role in variables:
            hint = (f" (or set actuators.{joint}.variables.omega: null if the FMU takes no joint rate)"
                    if role == "omega" else "")
            interface.variable(variables[role], ("input",), f"{role} of joint {joint}, actuators.{joint}.variables.{role}{hint}")
    interface.variable(variables["tau"], ("output",), f"tau of joint {joint}, actuators.{joint}.variables.tau")
    for role in ROLES + ("tau",):
        if role in variables:
            check_unit(interface, joint, role, variables[role])
    for role in PREVIEW_ROLES:  # optional: an FMU without a preview input gets none
        ahead = interface.variables.get(variables.get(role, role))
        if ahead is None or ahead.causality != "input":
            variables.pop(role, None)
    parameters = dict(entry.get("parameters") or {})
    # before any run: a value the FMU does not have, or outside its declared range, is the
    # scenario's mistake (a zero wire diameter passed to the FMU gave NaN at its first step)
    start_values(interface, parameters, f"actuators.{joint}.parameters")
    standalone = _standalone(joint, entry, interface)
    if standalone is not None:  # it takes the ones it has (ActuatorSpec.real_parameters)
        known = {n for n, v in standalone.variables.items() if v.causality == "parameter"}
        start_values(standalone, {k: v for k, v in parameters.items() if k in known},
                     f"actuators.{joint}.parameters (its standalone FMU)")
    return ActuatorSpec(joint=joint, interface=interface, variables=MappingProxyType(variables), kind=entry["kind"],
                        instance=entry.get("instance") or joint, parameters=MappingProxyType(parameters),
                        standalone=standalone)


def actuator_specs(entries: dict[str, dict]) -> dict[str, ActuatorSpec]:
    """One spec per joint (in JOINTS order); joints sharing an instance must name one FMU and kind,
    and map each joint to variables of its own."""
    specs = {joint: actuator_spec(joint, entries[joint]) for joint in JOINTS}
    for group in instance_groups(specs).values():
        first, used = group[0], {}
        for spec in group:
            if spec.fmu != first.fmu or spec.kind != first.kind:
                raise FmuError(f"actuators.{spec.joint}: shares instance '{spec.instance}' with {first.joint} "
                               "but names another FMU or kind")
            for role in spec.roles:
                var = spec.variables[role]
                if var in used:
                    raise FmuError(f"{spec.fmu}: variable '{var}' is mapped twice (actuators.{spec.joint}.variables.{role})")
                used[var] = spec.joint
    return specs


def instance_groups(specs: dict[str, ActuatorSpec]) -> dict[str, list[ActuatorSpec]]:
    """Joints per FMU instance, in JOINTS order."""
    groups: dict[str, list[ActuatorSpec]] = {}
    for joint in JOINTS:
        groups.setdefault(specs[joint].instance, []).append(specs[joint])
    return groups


def wire_joints(specs: dict[str, ActuatorSpec]) -> dict[str, dict[str, float]]:
    """Joints whose FMU models an SMA wire, with its parameter starts (what the sizing sizes)."""
    return {j: spec.wire_parameters for j, spec in specs.items() if spec.wire_parameters is not None}
