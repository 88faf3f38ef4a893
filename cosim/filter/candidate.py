"""One candidate (xed, xsd) of the walking-pattern filter, as the paper's Fig 5 stages:

1. ``pattern_stage``: the pattern and its ZMP margin (an unreachable or unstable one stops here);
2. ``torque_stage``: the torques the pattern needs, from the plant's ideal-tracking mode;
3. ``sizing_stage``: the sizing of each wire actuator (Eq 18, 19, 14, 17);
4. ``real_stage``: the real joint trajectories through the sized actuators (standalone, or the
   full plant) and the ZMP margin of the real motion.

``evaluate_candidate`` is a pure function of the scenario and the candidate, so that any worker
of any executor computes the same result.
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
import time
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

from ..actuation.chain import chain_run
from ..actuation.load import eq12_inertia, eq12_load_torque
from ..actuation.real import joint_run
from ..actuation.sizing import SizingError, size_actuators, sized_parameters, sizes_wires, sustained_torque
from ..actuation.spec import ActuatorSpec, actuator_specs
from ..errors import UserError
from ..fmi.instance import FmuRunError
from ..master.runs import WARMUP, pattern_torques
from ..model.body import JOINTS, LEGS
from ..model.chain import chain_motion, lowest_sole, sole_slide
from ..model.energy import CURRENT, POWER, joint_energy
from ..model.kinematics import UnreachableError
from ..model.motion import SWING
from ..model.verdict import SLIP_LIMIT, TILT_LIMIT, carrying, margin_holds, margin_reason, supporting_foot_tilt, windowed_margin
from ..model.zmp import NonFiniteSample, second_derivative
from ..model.real_motion import SOLE_TOLERANCE, real_motion_from_joints
from ..model.setup import Setup, pattern_of, setup
from ..model.trajectory import PatternError
from ..pipeline import cosimulate
from ..scenario import Scenario

NAN = float("nan")
REAL_ZMP = "the real motion's ZMP"  # what the fast path's margin is of, as its reason says


class Status(str, Enum):
    STABLE = "stable"
    UNSTABLE_REAL = "unstable_real"
    UNSTABLE_PATTERN = "unstable_pattern"
    UNREACHABLE = "unreachable"
    TRACKING_FAILED = "tracking_failed"
    SIZING_FAILED = "sizing_failed"
    FALLEN = "fallen"
    FMU_ERROR = "fmu_error"
    FMU_CRASH = "fmu_crash"      # the candidate's worker died in FMU code (filter/isolation.py)
    FMU_TIMEOUT = "fmu_timeout"  # no result within filter.candidate_timeout
    ERROR = "error"


SURFACE_COLUMNS = (["xed_m", "xsd_m", "status", "margin_planned_m", "margin_real_m", "min_sole_height_m", "max_slip_m"]
                   + [f"max_torque_{j}_Nm" for j in JOINTS] + [f"response_time_{j}_s" for j in JOINTS]
                   + [f"energy_{j}_J_per_step" for j in JOINTS] + [f"peak_current_{j}_A" for j in JOINTS]
                   + [f"work_{j}_J_per_step" for j in JOINTS] + ["reason"])
STAGES = ("pattern_s", "torques_s", "sizing_s", "actuators_s")


def _per_joint() -> dict[str, float]:
    return {j: NAN for j in JOINTS}


@dataclass
class CandidateResult:
    """One row of the surface; its fields define surface.csv's columns (SURFACE_COLUMNS)."""

    xed_m: float
    xsd_m: float
    status: Status = Status.ERROR
    reason: str = ""
    margin_planned_m: float = NAN
    margin_real_m: float = NAN
    min_sole_height_m: float = NAN   # the lowest a sole point goes in the real motion (< 0: below the floor)
    max_slip_m: float = NAN          # the largest slide of the feet over one double support (fast path)
    max_torque_Nm: dict[str, float] = field(default_factory=_per_joint)
    response_time_s: dict[str, float] = field(default_factory=_per_joint)
    # what the walk cost (cosim.model.energy), by the real stage that ran (the full co-simulation,
    # or the actuators alone on the fast path): each joint's electrical energy per step and peak
    # current (the SMA FMUs report them), its mechanical work
    energy_J_per_step: dict[str, float] = field(default_factory=_per_joint)
    peak_current_A: dict[str, float] = field(default_factory=_per_joint)
    work_J_per_step: dict[str, float] = field(default_factory=_per_joint)
    timing: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    detail: "CandidateDetail | None" = None  # what the best candidate's folder needs (not journaled)
    # a walk that fell (ideal tracking or the plant): how long it stood, in seconds from the
    # pattern's start (cosim design grades its trials by it; not a surface column)
    lasted_s: float = NAN
    # the largest turn of a supporting foot about the floor (rad; the verdict's tilt, by the real
    # stage that ran; cosim design grades an unstable walk by it; not a surface column)
    max_tilt_rad: float = NAN

    def row(self) -> dict:
        """The surface row (and the journal's line, with the timing)."""
        out = {"xed_m": self.xed_m, "xsd_m": self.xsd_m, "status": self.status.value,
               "margin_planned_m": self.margin_planned_m, "margin_real_m": self.margin_real_m,
               "min_sole_height_m": self.min_sole_height_m, "max_slip_m": self.max_slip_m}
        out.update({f"max_torque_{j}_Nm": self.max_torque_Nm[j] for j in JOINTS})
        out.update({f"response_time_{j}_s": self.response_time_s[j] for j in JOINTS})
        out.update({f"energy_{j}_J_per_step": self.energy_J_per_step[j] for j in JOINTS})
        out.update({f"peak_current_{j}_A": self.peak_current_A[j] for j in JOINTS})
        out.update({f"work_{j}_J_per_step": self.work_J_per_step[j] for j in JOINTS})
        out["reason"] = self.reason
        return out

    @classmethod
    def from_row(cls, row: dict) -> "CandidateResult":
        def number(v):
            return NAN if v is None else float(v)

        return cls(xed_m=float(row["xed_m"]), xsd_m=float(row["xsd_m"]), status=Status(row["status"]),
                   reason=row.get("reason") or "", margin_planned_m=number(row["margin_planned_m"]),
                   margin_real_m=number(row["margin_real_m"]), min_sole_height_m=number(row.get("min_sole_height_m")),
                   max_slip_m=number(row.get("max_slip_m")),
                   max_torque_Nm={j: number(row[f"max_torque_{j}_Nm"]) for j in JOINTS},
                   response_time_s={j: number(row[f"response_time_{j}_s"]) for j in JOINTS},
                   energy_J_per_step={j: number(row.get(f"energy_{j}_J_per_step")) for j in JOINTS},
                   peak_current_A={j: number(row.get(f"peak_current_{j}_A")) for j in JOINTS},
                   work_J_per_step={j: number(row.get(f"work_{j}_J_per_step")) for j in JOINTS},
                   timing={k: float(v) for k, v in (row.get("timing") or {}).items()})

    @property
    def key(self) -> str:
        return candidate_key(self.xed_m, self.xsd_m)


def candidate_key(xed: float, xsd: float) -> str:
    return f"{xed:.9f},{xsd:.9f}"


@dataclass
class CandidateDetail:
    pattern: object
    torques: dict[str, np.ndarray]
    sizing: dict
    real_joints: dict[str, np.ndarray] | None = None
    real_motion: dict[str, np.ndarray] | None = None
    run: object = None


class _Stop(Exception):
    """A stage ended the candidate with a status."""

    def __init__(self, status: Status, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


# ---------------------------------------------------------------- context

@dataclass(frozen=True)
class Context:
    """What a scenario fixes for all its candidates (made once per process)."""

    setup: Setup
    specs: dict[str, ActuatorSpec]
    real_trajectory: str  # the judge of the real motion: standalone, chain or plant (auto resolved)


# how each judge of the real motion is named to a user
JUDGES = {"standalone": "fast path, one joint at a time", "chain": "fast path's chain", "plant": "full co-simulation"}


def resolve_real_trajectory(choice: str, feet: str, specs: dict[str, ActuatorSpec]) -> str:
    """``filter.real_trajectory``'s judge; ``auto`` is the fast path measured to agree with the
    co-simulation: the chain on flat feet where every joint runs its own joint-interface FMU (the
    delay, the lag, the DC motors: there it agrees where one joint at a time does not on the DC
    motors, docs/judges.md, "The chain"), one joint at a time otherwise (rolling feet, which the
    chain does not stand on; a joint with a standalone model, as the SMA joints' siblings, whose
    own quasi-static equations are that joint's fast path and have not been measured on the
    chain)."""
    if choice != "auto":
        return choice
    if feet == "flat" and all(spec.standalone is None for spec in specs.values()):
        return "chain"
    return "standalone"


_CONTEXTS: dict[str, Context] = {}


def context_for(data: dict, source: str) -> Context:
    key = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
    if key not in _CONTEXTS:
        _CONTEXTS.clear()
        scenario = Scenario(data=data, source=source)
        specs = actuator_specs(scenario["actuators"])
        judge = resolve_real_trajectory(scenario["filter"]["real_trajectory"], scenario["gait"]["feet"], specs)
        _CONTEXTS[key] = Context(setup(scenario), specs, judge)
    return _CONTEXTS[key]


# ---------------------------------------------------------------- the stages

def pattern_stage(s: Setup, result: CandidateResult):
    try:
        pattern = pattern_of(s, result.xed_m, result.xsd_m)
    except (UnreachableError, PatternError) as exc:
        raise _Stop(Status.UNREACHABLE, str(exc)) from None
    result.margin_planned_m = pattern.min_margin()[0]  # as `cosim pattern` reports it
    if not margin_holds(result.margin_planned_m):
        raise _Stop(Status.UNSTABLE_PATTERN, margin_reason("the planned ZMP", result.margin_planned_m))
    return pattern


def torque_stage(s: Setup, pattern, result: CandidateResult) -> dict[str, np.ndarray]:
    run, table = pattern_torques(s, pattern)
    if not run.completed:
        result.lasted_s = min(float(run.time), float(pattern.time[-1]))
        raise _Stop(Status.TRACKING_FAILED, f"ideal tracking: {run.explain()}")
    first = int(s.run_up / s.scenario["filter"]["torque_time_step"])
    result.max_torque_Nm = {j: float(np.max(np.abs(table[f"tau_{j}"][first:]))) for j in JOINTS}
    return table


def sizing_stage(ctx: Context, table: dict, result: CandidateResult):
    try:
        sizing = size_actuators(ctx.setup, table, ctx.specs)
    except SizingError as exc:
        raise _Stop(Status.SIZING_FAILED, str(exc)) from None
    for j, js in sizing.items():
        result.response_time_s[j] = js.response_time
    return sizing, sized_parameters(sizing, ctx.specs)


def real_stage(ctx: Context, pattern, table: dict, parameters: dict, detail: CandidateDetail,
               result: CandidateResult) -> None:
    s = ctx.setup
    f = s.scenario["filter"]
    if ctx.real_trajectory == "plant":  # the pipeline's one co-simulation, as `cosim simulate` runs it
        with tempfile.TemporaryDirectory(prefix="cosim-cand-") as tmp:
            sim = cosimulate(s, pattern, ctx.specs, Path(tmp), parameters, table)
        run = sim.run
        detail.run = run
        _record_energy(sim.energy, result)
        if table is None:  # no ideal-tracking run before it: the largest torques the walk took
            detail.torques = run.table
            walked = np.asarray(run.table["time"]) >= s.run_up
            if walked.any():
                result.max_torque_Nm = {j: float(np.max(np.abs(np.asarray(run.table[f"tau_{j}"])[walked])))
                                        for j in JOINTS}
        if not run.result.completed:
            result.lasted_s = min(float(run.result.time), float(pattern.time[-1]))
            status = Status.FMU_ERROR if run.result.status.value == "fmu error" else Status.FALLEN
            raise _Stop(status, run.result.explain())
        result.margin_real_m = sim.verdict.margin_m
        result.max_slip_m = sim.verdict.max_slip_m
        result.max_tilt_rad = sim.verdict.max_tilt_rad
        result.min_sole_height_m = float(np.min(sim.motion["lowest_sole_y"]))
        if not sim.verdict.stable:
            raise _Stop(Status.UNSTABLE_REAL, sim.verdict.reason)
        return
    if ctx.real_trajectory == "chain":
        _chain_stage(ctx, pattern, table, parameters, detail, result)
        return
    inertia = eq12_inertia(s.body)
    h = f["torque_time_step"]
    dt = float(pattern.time[1] - pattern.time[0])
    real = {}
    # what the drives draw, in the plant trace's names (one instance per joint here), for
    # model.energy's one account of it
    drawn: dict[str, np.ndarray] = {"time": pattern.time}
    for j in JOINTS:
        # Eq 12 against the load the sizing assumed
        sustained = _sustained(pattern, table, h, j)
        load = eq12_load_torque(sustained, inertia[j], pattern.columns[j], dt)
        run = joint_run(ctx.specs[j], parameters.get(j, {}), inertia[j], pattern.time,
                        pattern.columns[j], load, f["standalone_step"], WARMUP, planned=sustained)
        real[j] = run.theta
        # the actuator's torque on its real joint is Eq 12's I_e θ̈ + τ_g (its damping term is
        # the joint's own loss)
        drawn[f"tau_{j}"] = inertia[j] * second_derivative(run.theta, dt) + load
        drawn[f"{j}_rate"] = np.gradient(run.theta, dt)
        for name, series in ((POWER, run.power), (CURRENT, run.current)):
            if series is not None:
                drawn[f"{j}.{name}"] = series
    _record_energy(joint_energy(drawn, {j: j for j in JOINTS}, s.gait.cycle_time), result)
    e = s.scenario["evaluation"]
    motion = real_motion_from_joints(s.body, pattern.time, real, float(pattern.columns["hip_x"][0]),
                                     s.gait.double_support_time, e["support_polygon"])
    detail.real_joints, detail.real_motion = real, motion.columns
    m = motion.columns
    result.margin_real_m = _real_margin(s, pattern, m)
    result.min_sole_height_m, result.max_slip_m = motion.min_sole_height, motion.max_slip
    if motion.min_sole_height < -SOLE_TOLERANCE:
        k = int(np.argmin(motion.columns["lowest_sole_y"]))
        raise _Stop(Status.UNSTABLE_REAL, f"the real chain puts a sole {-motion.min_sole_height * 1000:.1f} mm into the "
                                          f"floor at t = {pattern.time[k]:.3f} s (more than {SOLE_TOLERANCE * 1000:g} mm)")
    # the walk's one verdict: a supporting foot turned past the limit has tipped.  Its reference is
    # the pitch its own (real, lagging) joints give it with the trunk upright, not the plan's at the
    # same instant: the real chain walks the pattern late, and its feet with it
    upright = {f"foot_{leg}_theta": m[f"foot_{leg}_theta"] - m["trunk_theta"] for leg in LEGS}
    tilt = supporting_foot_tilt(upright, m, pattern.time >= s.run_up)
    result.max_tilt_rad = tilt.max_rad
    if tilt.max_rad > TILT_LIMIT:
        raise _Stop(Status.UNSTABLE_REAL, f"a supporting foot of the real chain tips {math.degrees(tilt.max_rad):.1f} deg "
                                          f"about the floor at t = {tilt.time_s:.3f} s (limit {math.degrees(TILT_LIMIT):g} deg)")
    if motion.max_slip > SLIP_LIMIT:  # the walk's one verdict (model.verdict): a foot that slides has slipped
        raise _Stop(Status.UNSTABLE_REAL, f"the real chain slides the feet {motion.max_slip * 1000:.1f} mm over a double "
                                          f"support (limit {SLIP_LIMIT * 1000:g} mm)")


def _sustained(pattern, table: dict, time_step: float, joint: str) -> np.ndarray:
    """The torque the sizing assumed at ``joint`` (the ideal-tracking run's, contact spikes averaged
    out), at the pattern's samples: the load of either fast path."""
    return np.interp(pattern.time, table["time"], sustained_torque(table[f"tau_{joint}"], time_step, settle=0.0))


def _real_margin(s: Setup, pattern, motion: dict) -> float:
    """The walk's one verdict's margin (model.verdict) of a fast path's real motion: the ZMP's
    running median against the support, so a foot brought down at a rate (a kink, Eq 6's one-sided
    stencil before it) decides no more than a touchdown in the plant does."""
    return windowed_margin(pattern.time, motion["zmp_x"], motion["support_min_x"], motion["support_max_x"], s.run_up,
                           motion["evaluated"], REAL_ZMP + " (Eq 6)")[0]


def _chain_stage(ctx: Context, pattern, table: dict, parameters: dict, detail: CandidateDetail,
                 result: CandidateResult) -> None:
    """The real motion of the six actuators on one chain (``actuation/chain.py``) and its verdict:
    the windowed margin of its own ZMP (Eq 6 on its motion) against the soles it stands on, its
    feet's tilt and slide against the walk's limits; a sole the chain puts into the floor is
    reported as the stage's lowest sole."""
    s = ctx.setup
    f = s.scenario["filter"]
    h = f["torque_time_step"]
    sustained = {j: _sustained(pattern, table, h, j) for j in JOINTS}  # the load the sizing assumed, as Eq 12's
    run = chain_run(s.body, ctx.specs, parameters, pattern.time, pattern.columns, sustained, f["standalone_step"], WARMUP)
    drawn: dict[str, np.ndarray] = {"time": pattern.time}
    for j in JOINTS:
        drawn[f"tau_{j}"], drawn[f"{j}_rate"] = run.torque[j], run.rate[j]
    _record_energy(joint_energy(drawn, {j: j for j in JOINTS}, s.gait.cycle_time), result)
    m = chain_motion(s.body, pattern.time, run.joints, run.base, run.contact, s.scenario["evaluation"]["support_polygon"])
    detail.real_joints, detail.real_motion = run.joints, m
    result.min_sole_height_m = lowest_sole(s.body, m)
    # the walk's one verdict (model.verdict, as the plant's foot_tilt): a foot carrying the robot
    # (half the floor's push or more) turned past the limit from its planned pitch has tipped
    # (before the chain falls), one that slides has slipped; then the margin
    loaded = carrying({leg: run.contact[leg] != SWING for leg in LEGS}, run.normal)
    tilt = supporting_foot_tilt({f"foot_{leg}_theta": pattern.columns[f"foot_{leg}_theta"] for leg in LEGS},
                                {**m, **{f"contact_{leg}": loaded[leg].astype(float) for leg in LEGS}},
                                pattern.time >= s.run_up)
    result.max_tilt_rad, result.max_slip_m = tilt.max_rad, sole_slide(s.body, m, run.contact)
    if tilt.max_rad > TILT_LIMIT:
        raise _Stop(Status.UNSTABLE_REAL, f"a loaded foot of the chain tips {math.degrees(tilt.max_rad):.1f} deg at "
                                          f"t = {tilt.time_s:.3f} s (limit {math.degrees(TILT_LIMIT):g} deg)")
    if run.left_at is not None:
        raise _Stop(Status.UNSTABLE_REAL, f"the chain falls at t = {run.left_at:.3f} s (a pitch or joint a radian from the "
                                          f"pattern's)")
    if result.max_slip_m > SLIP_LIMIT:
        raise _Stop(Status.UNSTABLE_REAL, f"the chain slides a foot {result.max_slip_m * 1000:.1f} mm over the floor "
                                          f"(limit {SLIP_LIMIT * 1000:g} mm)")
    result.margin_real_m = _real_margin(s, pattern, m)


def _record_energy(energy: dict, result: CandidateResult) -> None:
    """Each joint's electrical energy per step, peak current and mechanical work per step
    (model.energy) into the surface row; NaN where the actuator reports none."""
    nan = (lambda v: NAN if v is None else v)
    for j, e in energy.items():
        result.energy_J_per_step[j] = nan(e.electrical_J_per_step)
        result.peak_current_A[j] = nan(e.peak_current_A)
        result.work_J_per_step[j] = nan(e.mechanical_J_per_step)


# ---------------------------------------------------------------- one candidate

def evaluate_candidate(data: dict, source: str, xed: float, xsd: float, keep_detail: bool = False) -> CandidateResult:
    """One row of the surface (and, with ``keep_detail``, a stable candidate's detail).
    Whatever goes wrong in one candidate is recorded in its result; the sweep goes on."""
    result = CandidateResult(xed_m=float(xed), xsd_m=float(xsd))
    try:
        detail = _evaluate(context_for(data, source), result)
    except NonFiniteSample as exc:  # this candidate's numbers, not the scenario's mistake
        result.status, result.reason = Status.ERROR, str(exc)
        return result
    except UserError:  # the scenario's own mistakes stop the sweep with their one-line message
        raise
    except _Stop as stop:
        result.status, result.reason = stop.status, stop.reason
        return result
    except FmuRunError as exc:
        result.status, result.reason = Status.FMU_ERROR, str(exc)
        return result
    except Exception as exc:  # noqa: BLE001  (an FMU or a library failing in a way not foreseen)
        return CandidateResult(xed_m=float(xed), xsd_m=float(xsd), status=Status.ERROR,
                               reason=f"{type(exc).__name__}: {exc}".splitlines()[0], timing={})
    if margin_holds(result.margin_real_m):
        result.status = Status.STABLE
        result.detail = detail if keep_detail else None
    else:
        result.status, result.reason = Status.UNSTABLE_REAL, margin_reason(REAL_ZMP, result.margin_real_m)
    return result


def _evaluate(ctx: Context, result: CandidateResult) -> CandidateDetail:
    clock = _Clock(result.timing)
    s = ctx.setup
    with clock("pattern_s"):
        pattern = pattern_stage(s, result)
    if ctx.real_trajectory == "plant" and not sizes_wires(s.scenario["actuation"], ctx.specs):
        # nothing to size and no wire drive to preview the torque: the co-simulation is the first
        # run, as `cosim simulate` runs it, and its own torques are the joints' (real_stage)
        detail = CandidateDetail(pattern=pattern, torques=None, sizing={})
        try:
            with clock("actuators_s"):
                real_stage(ctx, pattern, None, {}, detail, result)
        except _Stop as stop:
            if stop.status is not Status.FALLEN:
                raise
            # a fall is the gait's where ideal tracking falls too (tracking_failed, as when that
            # run comes first): the run that tells which, made only for a walk that fell
            walked = dict(result.max_torque_Nm)
            with clock("torques_s"):
                torque_stage(s, pattern, result)
            result.max_torque_Nm = walked  # the walk's own, as for a walk that did not fall
            raise
        return detail
    with clock("torques_s"):
        table = torque_stage(s, pattern, result)
    with clock("sizing_s"):
        sizing, parameters = sizing_stage(ctx, table, result)
    detail = CandidateDetail(pattern=pattern, torques=table, sizing=sizing)
    with clock("actuators_s"):
        real_stage(ctx, pattern, table, parameters, detail, result)
    return detail


class _Clock:
    """CPU-side wall time per stage, recorded even when the stage ends the candidate."""

    def __init__(self, timing: dict):
        self.timing = timing

    def __call__(self, stage: str):
        self.stage = stage
        return self

    def __enter__(self):
        self.start = time.perf_counter()

    def __exit__(self, *exc):
        self.timing[self.stage] = time.perf_counter() - self.start
        return False


def grid_values(step_length: float, resolution: float) -> np.ndarray:
    """0 to Ds/2 in steps of the resolution (the last point is Ds/2 itself when it falls on the grid)."""
    n = int(math.floor(step_length / 2 / resolution + 1e-9))
    return np.round(np.arange(n + 1) * resolution, 9)
