"""Sizing the SMA actuator of each joint from the torques a pattern needs (Eq 17, 18, 19, 14).

Pure functions; the numbers go into the SMA FMUs as start parameters.  Per joint, from the
ideal-tracking torques tau(t) and the reference angle theta(t):

* bias spring: the wire can only pull (positive torque), so a preloaded spring supplies the
  negative side: preload tau_s0 = max(0, -min tau) (plus 10 % of the span), a soft stiffness
  k_s (half the torque span over the joint's range), neutral at the lowest angle theta0;
* Eq 18: the wire must deliver the largest tau + spring torque, M_wire, at the rated stress:
  n d^2 = 4 M_wire / (pi sigma_max r_p).  Among the commercial diameters the thinnest one that
  needs at most ``max_wires`` wires is chosen, because Eq 17 makes a thin wire fast;
* Eq 14: the wire's length makes the joint's stroke (theta_max - theta_min) a strain change the
  wire can recover while still carrying sigma_max: l0 = 2 r_p (range) / stroke_strain, with
  stroke_strain = min(max_strain - eps_l, eps_L - sigma_max / D) (eps_L = -Omega/D, the
  transformation strain of Eq 15);
* Eq 19: the voltage that holds the wire at A_f + 5 K against convection (Eq 16 at steady
  state), V^2 = 4 rho_A h_c l0^2 (A_f + 5 - T_inf) / d, with A_f raised by the rated stress
  (sigma_max / C_A, the stress-shifted temperatures of the SMA model); the drive may apply
  ``overdrive`` times that, within the scenario's max_voltage; that temperature must stay below
  the wire's limit T_max (``actuation.max_temperature``) less the drive's guard band;
* Eq 17: the response time tau = rho c_p d / (4 h_c); the drive's thermal lead and its preview
  of the pattern are 0.35 of it (``LEAD_FRACTION``, chosen by benchmarks/tracking.py: of 0.35,
  0.5, 0.75 and 1.0, 0.35 gave the lowest worst-joint RMS error relative to the Eq 17 lag's).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from ..errors import UserError
from ..fmi.bundled import bundled_fmu
from ..fmi.fmu import open_fmu
from .load import ZETA, eq12_damping, eq12_inertia
from .spec import WORM_WIRES, ActuatorSpec, wire_joints


class SizingError(UserError):
    """No commercial wire, count and voltage satisfy the joint's needs."""


@dataclass(frozen=True)
class Material:
    """The wire material an FMU declares.  Its defaults are declared once, in modelica/
    (``SMAActuators.WireMaterial``: the paper's appendix and Flexinol), and read here from the
    project's standalone SMA FMU."""

    rho: float
    c_p: float
    h_c: float
    T_inf: float
    resistivity_M: float
    resistivity_A: float
    A_s: float
    A_f: float
    D: float
    Omega: float
    epsilon_l: float
    C_A: float

    @classmethod
    def from_parameters(cls, start: dict[str, float]) -> "Material":
        """The material an FMU declares (its parameters' start values), the defaults for the rest."""
        base = asdict(cls.default())
        base.update({k: float(start[k]) for k in cls.__dataclass_fields__ if k in start})
        return cls(**base)

    @classmethod
    def default(cls) -> "Material":
        return _default_material()


@dataclass(frozen=True)
class JointSizing:
    joint: str
    max_torque: float        # N.m, max |tau| of the pattern (the paper's M_max per joint)
    wire_torque: float       # N.m, M_wire of Eq 18 (largest tau plus the spring's torque)
    diameter: float          # m
    wires: int
    length: float            # m
    voltage: float           # V, Eq 19 holding voltage
    max_voltage: float       # V, the drive's limit
    response_time: float     # s, Eq 17
    spring_preload: float    # N.m
    spring_stiffness: float  # N.m/rad
    theta0: float            # rad
    angle_range: float       # rad
    inertia: float           # kg m^2, the joint's own load inertia (Eq 12's I_e)
    pulley_radius: float     # m
    max_temperature: float   # K, the wire's limit T_max
    max_stress: float        # Pa, the rated stress sigma_max of Eq 18

    def fmu_parameters(self, material: Material) -> dict[str, float]:
        """Start values of the SMA FMUs that realise this sizing, and of the drive: its thermal
        lead and preview from Eq 17 (``LEAD_FRACTION``), the model's default feedback gains."""
        lead = LEAD_FRACTION * self.response_time
        return {"d": self.diameter, "n": float(self.wires), "l0": self.length, "theta0": self.theta0,
                "k_s": self.spring_stiffness, "tau_s0": self.spring_preload, "V_max": self.max_voltage,
                "tau_lead": lead, "preview_time": lead, "T_max": self.max_temperature,
                "sigma_max": self.max_stress, "I_e": self.inertia, "r_p": self.pulley_radius,
                "c_r": self.joint_damping(material)}

    def wire_stiffness(self, material: Material, pulley_radius: float) -> float:
        """d tau_w / d theta of the loaded wire (Eq 13-15 linearised), N.m/rad."""
        area = math.pi / 4 * self.wires * self.diameter ** 2
        return area * material.D * 2 * pulley_radius ** 2 / self.length

    def joint_damping(self, material: Material, pulley_radius: float | None = None, zeta: float = ZETA) -> float:
        """c_r of Eq 12 that damps the wire-loaded joint's mechanical mode at ``zeta``: the paper
        gives no value, and a joint with only its bearing friction rings for seconds."""
        r_p = pulley_radius if pulley_radius is not None else self.pulley_radius
        return eq12_damping(self.wire_stiffness(material, r_p), self.inertia, zeta)

    def as_row(self) -> dict:
        return asdict(self)


def sustained_torque(torque: np.ndarray, time_step: float, window: float = 0.05, settle: float = 0.05) -> np.ndarray:
    """The torque a wire must sustain: a moving average over ``window`` (an SMA wire, with a
    response time near a second, cannot follow the millisecond spikes of contact impacts),
    without the first ``settle`` seconds (the robot landing from the pattern's start pose)."""
    k = max(1, int(round(window / time_step)))
    smooth = np.convolve(torque, np.ones(k) / k, mode="same")
    return smooth[int(round(settle / time_step)):]


def eq18_wire_section(torque: float, max_stress: float, pulley_radius: float) -> float:
    """Eq 18: n d^2 = 4 M / (pi sigma_max r_p), in m^2."""
    return 4.0 * torque / (math.pi * max_stress * pulley_radius)


def eq17_response_time(diameter: float, material: Material | None = None) -> float:
    """Eq 17: tau = rho c_p d / (4 h_c), the lumped time constant of Eq 16."""
    material = material or Material.default()
    return material.rho * material.c_p * diameter / (4.0 * material.h_c)


LEAD_FRACTION = 0.35  # the drive's thermal lead and preview, as a fraction of Eq 17's time constant
GUARD_BAND = 5.0      # K below T_max where the drive's voltage limit falls to zero (SMADrive.T_guard)


def hold_temperature(material: Material, stress: float) -> float:
    """Eq 19's working temperature, A_f + 5 K, with A_f raised by the stress (sigma / C_A)."""
    return material.A_f + max(stress, 0.0) / material.C_A + 5.0


def holding_voltage(diameter: float, length: float, material: Material, rise: float) -> float:
    """Eq 16 at steady state, austenite resistance: V^2 = 4 rho_A h_c l0^2 rise / d."""
    return 2.0 * length * math.sqrt(material.resistivity_A * material.h_c * max(rise, 0.0) / diameter)


def eq19_voltage(diameter: float, length: float, material: Material | None = None, stress: float = 0.0) -> float:
    """Eq 19: the voltage that holds the wire at A_f + 5 K (A_f shifted by ``stress``)."""
    material = material or Material.default()
    return holding_voltage(diameter, length, material, hold_temperature(material, stress) - material.T_inf)


def choose_wires(torque: float, diameters, max_stress: float, pulley_radius: float, max_wires: int) -> tuple[float, int]:
    """The thinnest commercial diameter, and its wire count, that carries ``torque`` (Eq 18)."""
    section = eq18_wire_section(torque, max_stress, pulley_radius)
    for d in sorted(diameters):
        n = max(1, math.ceil(section / d ** 2 - 1e-12))
        if n <= max_wires:
            return d, n
    d = max(diameters)
    raise SizingError(f"Eq 18 needs n d^2 = {section:.3g} m^2 for {torque:.3g} N.m: more than {max_wires} wires "
                      f"of the thickest diameter {d * 1e6:.0f} um (raise actuation.max_wires or the pulley radius)")


def size_joint(joint: str, torque: np.ndarray, angle: np.ndarray, inertia: float, *, max_stress: float,
               pulley_radius: float, max_strain: float, diameters, max_wires: int, max_voltage: float,
               overdrive: float, max_temperature: float = 393.15, material: Material | None = None) -> JointSizing:
    """Sizing of one joint from its torque and angle over the pattern (arrays over time)."""
    material = material or Material.default()
    tau_min, tau_max = float(np.min(torque)), float(np.max(torque))
    span = max(tau_max - tau_min, 1e-6)
    theta_min, theta_max = float(np.min(angle)), float(np.max(angle))
    angle_range = max(theta_max - theta_min, 0.05)  # a nearly still joint still needs a little stroke
    preload = max(0.0, -tau_min) + 0.1 * span
    stiffness = 0.5 * span / angle_range
    wire_torque = tau_max + preload + stiffness * angle_range
    d, n = choose_wires(wire_torque, diameters, max_stress, pulley_radius, max_wires)
    stroke = min(max_strain - material.epsilon_l, -material.Omega / material.D - max_stress / material.D)
    if stroke <= 0:
        raise SizingError(f"{joint}: the wire has no usable stroke (max_strain {max_strain} <= prestrain)")
    length = 2.0 * pulley_radius * angle_range / stroke
    hot = hold_temperature(material, max_stress)
    if hot > max_temperature - GUARD_BAND:
        raise SizingError(f"{joint}: Eq 19 holds the wire at {hot:.1f} K (A_f + 5 K at {max_stress / 1e6:.0f} MPa), "
                          f"above actuation.max_temperature = {max_temperature:g} K less the drive's "
                          f"{GUARD_BAND:g} K guard band")
    volts = eq19_voltage(d, length, material, max_stress)
    if volts > max_voltage:
        raise SizingError(f"{joint}: Eq 19 needs {volts:.1f} V to heat a {length * 100:.1f} cm wire, "
                          f"above actuation.max_voltage = {max_voltage:g} V")
    return JointSizing(joint=joint, max_torque=float(np.max(np.abs(torque))), wire_torque=wire_torque,
                       diameter=d, wires=n, length=length, voltage=volts,
                       max_voltage=min(max_voltage, overdrive * volts), response_time=eq17_response_time(d, material),
                       spring_preload=preload, spring_stiffness=stiffness, theta0=theta_min,
                       angle_range=angle_range, inertia=inertia, pulley_radius=pulley_radius,
                       max_temperature=max_temperature, max_stress=max_stress)


# ---------------------------------------------------------------- the worm-gear joint

WORM_RANGE_MARGIN = 1.1            # the stroke covers the pattern's range and 10 % more (the feedback's room)


def worm_efficiencies(lead_angle: float, mu: float) -> tuple[float, float]:
    """A worm's (power screw's) efficiencies, as SMAActuators.SelfLockingWormDrive declares them:
    worm driving the gear tan(lambda) / tan(lambda + rho), gear driving the worm
    tan(lambda - rho) / tan(lambda), rho = atan(mu); the second is negative when self-locking."""
    rho = math.atan(mu)
    return math.tan(lead_angle) / math.tan(lead_angle + rho), math.tan(lead_angle - rho) / math.tan(lead_angle)


def worm_breakaway(torque: np.ndarray, ratio: float, lead_angle: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """The worm torques that turn the gear forwards and backwards against the joint torques
    ``torque`` (the model's tau_forward, tau_backward)."""
    forward, back = worm_efficiencies(lead_angle, mu)
    tau = np.asarray(torque, dtype=float)
    fwd = tau / ratio * np.where(tau > 0, 1.0 / forward, back)
    bwd = tau / ratio * np.where(tau > 0, back, 1.0 / forward)
    return fwd, bwd


@dataclass(frozen=True)
class WormSizing:
    """Sizing of the antagonistic pair on a self-locking worm (``SMAActuators.SMAWormJoint``):
    each bundle carries the worm's breakaway torque alone (the other one slack) at the rated
    stress (Eq 18 through the worm: M = max tau_forward, -tau_backward), and its stroke turns the
    joint over the pattern's range (Eq 14 through the ratio N)."""

    joint: str
    max_torque: float        # N.m, max |tau| of the pattern
    wire_torque: float       # N.m, on the worm: the largest breakaway torque
    diameter: float          # m
    wires: int               # per bundle
    length: float            # m
    voltage: float           # V, Eq 19 holding voltage
    max_voltage: float       # V, the drive's limit
    response_time: float     # s, Eq 17
    ratio: float             # N
    efficiency_forward: float
    efficiency_back: float   # < 0: self-locking
    theta0: float            # rad, centre of the stroke
    phi0: float              # rad, the gear's start angle (the pattern's first)
    angle_range: float       # rad, the stroke (both ways)
    centre_strain: float     # epsilon_c
    pulley_radius: float     # m, the worm's drum
    max_temperature: float   # K
    max_stress: float        # Pa

    def fmu_parameters(self, material: Material) -> dict[str, float]:
        lead = LEAD_FRACTION * self.response_time
        out = {"N": self.ratio, "theta0": self.theta0, "phi0": self.phi0, "epsilon_c": self.centre_strain,
               "preview_time": lead}
        for w in WORM_WIRES:
            out.update({f"{w}.d": self.diameter, f"{w}.n": float(self.wires), f"{w}.l0": self.length,
                        f"{w}.r_p": self.pulley_radius, f"{w}.V_max": self.max_voltage, f"{w}.tau_lead": lead,
                        f"{w}.T_max": self.max_temperature, f"{w}.sigma_max": self.max_stress})
        return out

    def as_row(self) -> dict:
        return asdict(self)


# single-start worm gear sets are sold in these ratios (e.g. the KHK and Boston Gear catalogues)
WORM_RATIOS = (10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0)


def size_worm_joint(joint: str, torque: np.ndarray, angle: np.ndarray, *, design: dict[str, float],
                    max_stress: float, pulley_radius: float, diameters, max_wires: int, max_voltage: float,
                    overdrive: float, max_temperature: float = 393.15, material: Material | None = None,
                    ratios=WORM_RATIOS) -> WormSizing:
    """Sizing of one worm-gear joint; ``design``: the FMU's lead_angle and mu (after the
    scenario's parameters), and N if the scenario fixes it (else a ratio of ``ratios`` is chosen).

    The wire's length is proportional to N (the worm turns N times the joint) and its section to
    1/N, so every ratio needs the same volume of wire (the same work, Eq 18 x Eq 14); what N
    changes is Eq 19's voltage, which grows as l0 / sqrt(d).  So: the thinnest diameter (Eq 17:
    the fastest) that some ratio can drive with the drive's overdrive within max_voltage and at
    most max_wires wires; of those ratios, the largest (the fewest wires).

    Each bundle carries the largest breakaway torque at ``max_stress``.  While a wire pulls against the load, the worm holds the joint against a
    rising load but not against a falling one: the wire then contracts elastically, and the joint
    gives dtau / (eta_forward N^2 k) (k: the wire's stiffness on the drum), which for a bundle
    sized at sigma comes to a stiffness of D s tau_max / (2 sigma h) whatever N is (s the strain
    span of the stroke, h half the joint's stroke).  A lower max_stress stiffens it (and the
    drive, which never aims a wire above it, keeps less strain in the wire to give)."""
    material = material or Material.default()
    lead_angle, mu = float(design["lead_angle"]), float(design["mu"])
    forward, back = worm_efficiencies(lead_angle, mu)
    theta_min, theta_max = float(np.min(angle)), float(np.max(angle))
    half_range = WORM_RANGE_MARGIN * max(0.5 * (theta_max - theta_min), 0.025)
    # each wire between its prestrain (cold, extended) and the strain that still carries sigma_max
    # (hot, contracted): the centre halfway, half that span each way (Eq 14, 15)
    short = max_stress / material.D
    if short >= material.epsilon_l:
        raise SizingError(f"{joint}: the wire has no usable stroke (sigma_max / D >= the prestrain)")
    centre = 0.5 * (material.epsilon_l + short)
    hot = hold_temperature(material, max_stress)
    if hot > max_temperature - GUARD_BAND:
        raise SizingError(f"{joint}: Eq 19 holds the wire at {hot:.1f} K, above actuation.max_temperature = "
                          f"{max_temperature:g} K less the drive's {GUARD_BAND:g} K guard band")
    candidates = (float(design["N"]),) if "N" in design else tuple(ratios)

    def option(ratio: float, d: float, headroom: float):
        fwd, bwd = worm_breakaway(torque, ratio, lead_angle, mu)
        wire_torque = float(max(np.max(fwd), np.max(-bwd), 1e-9))
        n = max(1, math.ceil(eq18_wire_section(wire_torque, max_stress, pulley_radius) / d ** 2 - 1e-12))
        length = 2.0 * pulley_radius * ratio * half_range / (0.5 * (material.epsilon_l - short))
        volts = eq19_voltage(d, length, material, max_stress)
        if n > max_wires or headroom * volts > max_voltage:
            return None
        return wire_torque, n, length, volts

    # with the overdrive's headroom if any diameter allows it, else within max_voltage at all (a
    # drive with no headroom heats no faster than Eq 19 holds)
    for headroom in (overdrive, 1.0):
        for d in sorted(diameters):
            found = [(r, o) for r in sorted(candidates, reverse=True) if (o := option(r, d, headroom))]
            if found:
                ratio, (wire_torque, n, length, volts) = found[0]
                return WormSizing(
                    joint=joint, max_torque=float(np.max(np.abs(torque))), wire_torque=wire_torque, diameter=d,
                    wires=n, length=length, voltage=volts, max_voltage=min(max_voltage, overdrive * volts),
                    response_time=eq17_response_time(d, material), ratio=ratio, efficiency_forward=forward,
                    efficiency_back=back, theta0=0.5 * (theta_min + theta_max), phi0=float(angle[0]),
                    angle_range=2 * half_range, centre_strain=centre, pulley_radius=pulley_radius,
                    max_temperature=max_temperature, max_stress=max_stress)
    raise SizingError(f"{joint}: no worm ratio of {', '.join(f'{r:g}' for r in candidates)} and wire of "
                      f"{min(diameters) * 1e6:.0f}-{max(diameters) * 1e6:.0f} um carries "
                      f"{float(np.max(np.abs(torque))):.3g} N.m over {2 * half_range:.2f} rad with at most "
                      f"{max_wires} wires within actuation.max_voltage = {max_voltage:g} V")


@lru_cache(maxsize=1)
def _default_material() -> Material:
    variables = open_fmu(bundled_fmu("SMAJointStandalone.fmu")).variables
    return Material(**{k: float(variables[k].start) for k in Material.__dataclass_fields__})


# ---------------------------------------------------------------- a scenario's actuators

def sizes_wires(actuation: dict, specs: dict[str, ActuatorSpec]) -> bool:
    """Whether the scenario sizes any wire (``actuation.sizing: auto`` and a joint whose FMU models
    one).  Only then does a co-simulation need the pattern's ideal-tracking torques first: Eq 18's
    M_max, and the wire drives' torque preview."""
    return actuation["sizing"] == "auto" and bool(wire_joints(specs))


def size_actuators(setup, table: dict[str, np.ndarray], specs: dict[str, ActuatorSpec]) -> dict[str, "JointSizing | WormSizing"]:
    """The sizing of every joint whose FMU models a wire (``actuation.sizing: auto``), from the
    ideal-tracking torque table (time, ``tau_<joint>``, ``<joint>_ref``)."""
    a = setup.scenario["actuation"]
    if a["sizing"] != "auto":
        return {}
    inertia = eq12_inertia(setup.body)
    dt = float(table["time"][1] - table["time"][0])
    sizing = {}
    for joint, params in wire_joints(specs).items():
        if specs[joint].is_wire_pair:
            # N is the sizing's to choose unless the scenario fixes it
            design = {**{k: v for k, v in params.items() if k != "N"}, **specs[joint].parameters}
            sizing[joint] = size_worm_joint(
                joint, sustained_torque(table[f"tau_{joint}"], dt, settle=setup.run_up), table[f"{joint}_ref"],
                design=design, max_stress=a["max_stress"], pulley_radius=a["pulley_radius"],
                diameters=a["wire_diameters"], max_wires=a["max_wires"], max_voltage=a["max_voltage"],
                overdrive=a["overdrive"], max_temperature=a["max_temperature"], material=Material.from_parameters(params))
            continue
        sizing[joint] = size_joint(
            # the run-up (first double support) is left out: the landing from the start pose
            joint, sustained_torque(table[f"tau_{joint}"], dt, settle=setup.run_up), table[f"{joint}_ref"],
            inertia[joint], max_stress=a["max_stress"], pulley_radius=a["pulley_radius"], max_strain=a["max_strain"],
            diameters=a["wire_diameters"], max_wires=a["max_wires"], max_voltage=a["max_voltage"],
            overdrive=a["overdrive"], max_temperature=a["max_temperature"], material=Material.from_parameters(params))
    return sizing


def sized_parameters(sizing: dict[str, JointSizing], specs: dict[str, ActuatorSpec]) -> dict[str, dict[str, float]]:
    """FMU start values per joint from the sizing (each FMU takes the ones it has)."""
    out = {}
    for joint, js in sizing.items():
        out[joint] = js.fmu_parameters(Material.from_parameters(specs[joint].wire_parameters or {}))
    return out

