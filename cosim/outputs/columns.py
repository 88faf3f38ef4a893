"""The unit, description and source of every column the CSVs hold, written beside each CSV in
``<name>.columns.json``, its Frictionless Tabular Data Resource (``outputs.files.csv_resource``;
SI units, "1" for dimensionless).  FMU output columns
(``<instance>.<variable>``) take theirs from the FMU's modelDescription.  A column no rule knows
is an error: a new column must be described here before it can be written."""

from __future__ import annotations

import re

from ..model.body import JOINTS, SEGMENT_NAMES

_J = "(?P<j>" + "|".join(JOINTS) + ")"
_S = "(?P<s>" + "|".join(SEGMENT_NAMES) + ")"
_A = "(?P<a>x|y)"

# (pattern, unit, description, source); {j}, {s}, {a} are the matched joint, segment and axis
RULES: list[tuple[str, str, str, str]] = [
    ("time", "s", "time from the pattern's start (the co-simulation's walk starts after the warm-up)", "cosim"),
    (f"{_J}_ref", "rad", "reference angle of joint {j} (the planned pattern)", "pattern"),
    (f"{_J}", "rad", "angle of joint {j}", "pattern or plant"),
    (f"{_J}_rate", "rad/s", "angular rate of joint {j}", "plant"),
    (f"tau_{_J}", "N.m", "torque applied at joint {j}", "plant (actuator FMU or ideal tracking)"),
    (f"{_J}_{_A}", "m", "{a} of joint {j} (x forward, y up)", "pattern"),
    (f"{_S}_{_A}", "m", "{a} of the centre of mass of segment {s}", "pattern or plant"),
    (f"{_S}_theta", "rad", "absolute orientation of segment {s} from the vertical", "kinematics"),
    ("hip_x|hip_y", "m", "hip position (x forward, y up)", "pattern"),
    ("base_x|base_y", "m", "hip position of the simulated robot (x forward, y up)", "plant"),
    ("trunk_pitch", "rad", "trunk pitch of the simulated robot", "plant"),
    ("zmp_x", "m", "zero-moment point (Eq 6)", "evaluation"),
    ("support_min_x|support_max_x", "m", "rear and front ends of the support polygon (-inf/+inf or blank where "
     "no foot supports: the first sample of a simulation, before contact)", "evaluation"),
    ("margin", "m", "ZMP stability margin: distance inside the support polygon (negative outside; blank where "
     "there is no polygon)", "evaluation"),
    ("evaluated", "1", "1 where Eq 6 is evaluated, 0 at the instants of a contact change (a contact phase "
     "shorter than the 4-point stencil: the velocity may jump there, and margins leave these out)", "evaluation"),
    ("zmp_cop_x", "m", "centre of pressure of the contact forces (blank without contact)", "plant"),
    ("contact_(?P<f>r|l)_(?P<c>fx|fy)", "N", "contact force on foot {f}, component {c}", "plant"),
    ("contact_(?P<f>r|l)_(?P<c>xmin|xmax)", "m", "{c}: first or last x of the points where the floor pushes on "
     "foot {f} (blank where it carries none)", "plant"),
    ("contact_(?P<f>r|l)", "1", "contact code of foot {f}: 0 swing, 1 toe, 2 heel, 3 flat", "evaluation"),
    ("fallen", "1", "1 once the robot has fallen", "plant"),
    ("lowest_sole_y", "m", "height of the lowest sole corner (negative: below the floor)", "kinematics"),
    # segments.csv
    ("segment|winter_segment", "1", "segment name (this model's, Winter's)", "body model (Table I)"),
    ("length_m", "m", "segment length", "body model (Table I)"),
    ("mass_kg", "kg", "segment mass", "body model (Table I)"),
    ("com_from_proximal_m", "m", "centre of mass from the proximal joint", "body model (Table I)"),
    ("com_fraction_from_proximal", "1", "centre of mass as a fraction of the length", "body model (Table I)"),
    ("radius_of_gyration_m", "m", "radius of gyration about the centre of mass", "body model (Table I)"),
    ("inertia_kgm2", "kg.m2", "moment of inertia about the centre of mass", "body model (Table I)"),
    # surface.csv
    ("xed_m|xsd_m", "m", "the candidate's xed or xsd (Eq 5's control parameters)", "filter"),
    ("status", "1", "the candidate's status (stable, unstable_real, ... ; see docs/filter.md)", "filter"),
    ("reason", "1", "why the candidate stopped, in words", "filter"),
    ("margin_planned_m", "m", "the planned pattern's minimum ZMP margin", "filter"),
    ("margin_real_m", "m", "the real motion's windowed ZMP margin (a 50 ms running median) after the run-up, as the walk's one verdict takes it", "filter"),
    ("min_sole_height_m", "m", "lowest sole corner of the real motion", "filter"),
    ("max_slip_m", "m", "largest slide of the feet over one double support (fast path)", "filter"),
    (f"max_torque_{_J}_Nm", "N.m", "largest torque of joint {j} in ideal tracking after the run-up (with --plant and "
     "no wire to size, in the co-simulation, which then runs without an ideal-tracking run first)", "filter"),
    (f"response_time_{_J}_s", "s", "Eq 17's response time of joint {j}'s sized wire", "sizing"),
    (f"energy_{_J}_J_per_step", "J", "electrical energy into joint {j}'s wires per step (one Tc), by the real stage "
     "that ran: the full co-simulation, or on the fast path the standalone actuator (NaN for an FMU that reports no "
     "power_out)", "cosim.model.energy"),
    (f"peak_current_{_J}_A", "A", "largest current joint {j}'s drive draws, by the real stage that ran",
     "cosim.model.energy"),
    (f"work_{_J}_J_per_step", "J", "positive mechanical work of joint {j}'s actuator per step, by the real stage that "
     "ran (on the fast path from Eq 12's torque I_e θ̈ + τ_g at the real joint's rate)", "cosim.model.energy"),
    # trials.csv and pareto.csv of cosim design (the sampled keys' columns take their key's unit)
    ("number", "1", "the trial's number in the study", "design"),
    ("state", "1", "Optuna's state of the trial (complete, fail, running)", "design"),
    ("stage", "1", "how far the trial got: invalid, unreachable, plan, ideal (fell in ideal tracking), fast, plant, or feasible (it walks)", "design"),
    ("speed_m_s", "m/s", "walking speed Ds / Tc (objective, up)", "design"),
    ("margin_m", "m", "the walk's windowed ZMP margin in the full co-simulation (objective, up); the planned margin "
     "where the plan stopped it", "design"),
    ("energy_J_per_m", "J/m", "electrical energy of the wires per metre walked (objective, down; wire actuators)",
     "design"),
    ("planned_margin_m", "m", "the trial's planned ZMP margin", "design"),
    ("lasted_s", "s", "a trial that fell (in ideal tracking or the co-simulation): the simulated time it stood, which "
     "grades it for the sampler", "design"),
    # actuators.csv (the sizing, one row per joint)
    ("joint", "1", "the joint", "sizing"),
    ("max_torque", "N.m", "largest torque the joint needs (the paper's M_max)", "sizing"),
    ("wire_torque", "N.m", "torque the wire must deliver (Eq 18's M)", "sizing"),
    ("diameter", "m", "wire diameter", "sizing (Eq 18)"),
    ("wires", "1", "number of wires in parallel (Eq 18's n)", "sizing (Eq 18)"),
    ("length", "m", "wire length (Eq 14)", "sizing"),
    ("voltage", "V", "Eq 19's holding voltage", "sizing"),
    ("max_voltage", "V", "the drive's voltage limit", "sizing"),
    ("response_time", "s", "Eq 17's time constant", "sizing"),
    ("spring_preload", "N.m", "bias spring preload", "sizing"),
    ("spring_stiffness", "N.m/rad", "bias spring stiffness", "sizing"),
    ("theta0", "rad", "joint angle of the wire's prestrain (bias spring); of the stroke's centre (worm)", "sizing"),
    # the worm-gear joint's (SMAWormJoint)
    ("ratio", "1", "worm ratio N: turns of the worm per turn of the joint", "sizing (worm)"),
    ("efficiency_forward", "1", "the worm driving the gear: tan(lambda) / tan(lambda + rho)", "sizing (worm)"),
    ("efficiency_back", "1", "the gear driving the worm: tan(lambda - rho) / tan(lambda), negative when self-locking",
     "sizing (worm)"),
    ("phi0", "rad", "the gear's start angle (the pattern's first joint angle)", "sizing (worm)"),
    ("centre_strain", "1", "each wire's strain at the stroke's centre (epsilon_c)", "sizing (worm)"),
    ("angle_range", "rad", "the joint's angle range over the pattern", "sizing"),
    ("inertia", "kg.m2", "the joint's load inertia (Eq 12's I_e)", "sizing"),
    ("pulley_radius", "m", "pulley radius r_p (the worm's drum, for the worm-gear joint)", "sizing"),
    ("max_temperature", "K", "the wire's temperature limit T_max", "sizing"),
    ("max_stress", "Pa", "the rated stress sigma_max", "sizing"),
]
_COMPILED = [(re.compile(p + r"\Z"), unit, text, source) for p, unit, text, source in RULES]


class UndescribedColumn(ValueError):
    """A column that no rule of ``RULES`` describes (a programming error, not bad input)."""


def describe(columns, fmu_columns: dict[str, dict] | None = None) -> dict[str, dict]:
    """Unit, description and source per column; ``fmu_columns``: ``<instance>.<variable>`` ->
    ``{"unit", "description", "source"}`` from the FMUs' modelDescriptions."""
    fmu_columns = fmu_columns or {}
    out = {}
    for name in columns:
        if name in fmu_columns:
            out[name] = fmu_columns[name]
            continue
        for pattern, unit, text, source in _COMPILED:
            m = pattern.match(name)
            if m:
                out[name] = {"unit": unit, "description": text.format(**m.groupdict()), "source": source}
                break
        else:
            raise UndescribedColumn(f"column {name!r} has no unit and description in cosim/outputs/columns.py")
    return out


def fmu_columns_of(specs) -> dict[str, dict]:
    """``<instance>.<output>`` -> the output's unit and description, for every actuator FMU."""
    out = {}
    for spec in specs.values():
        for name in spec.interface.recorded():
            var = spec.interface.variables[name]
            out[f"{spec.instance}.{name}"] = {"unit": var.unit or "1", "description": var.description,
                                              "source": f"FMU {spec.interface.path.name} ({spec.interface.model_name})"}
    return out
