"""The one-pattern pipeline (``cosim simulate``, ``cosim.simulate``): one pattern on the PyBullet
biped, ideally tracked or driven by the actuator FMUs (sized from the pattern's torques), and what
it writes.  Flow: scenario -> setup
-> pattern -> (ideal run -> sizing) -> co-simulation -> real motion -> outputs."""

from __future__ import annotations

import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .actuation.sizing import JointSizing, size_actuators, sized_parameters, sizes_wires
from .actuation.spec import actuator_specs
from .errors import UserError
from .master.runs import Run, pattern_torques, simulate_pattern, steps_per_sample
from .model.body import JOINTS, LEGS
from .model.energy import joint_energy
from .model.kinematics import segment_orientations
from .model.motion import cop_zmp_rms, trace_motion
from .model.pattern import Pattern
from .model.setup import Setup, requested_pattern
from .model.verdict import WalkVerdict, walk_verdict
from .outputs import figures, files
from .outputs.columns import fmu_columns_of
from .outputs.pattern import write_pattern_outputs
from .outputs.provenance import provenance


@dataclass
class Simulated:
    """One simulation, before anything is written: what ``simulate`` writes and the API returns."""

    setup: Setup
    pattern: Pattern
    xed: float
    xsd: float
    run: Run
    motion: dict
    sizing: dict[str, JointSizing]
    summary: dict
    fmu_columns: dict  # <instance>.<output> -> unit, description, source (the FMUs' own)

    def frame(self) -> pd.DataFrame:
        """simulation.csv's table: the trace and the motion computed from it."""
        table = dict(self.run.table)
        table.update(self.motion)
        return pd.DataFrame(table)


@dataclass
class Cosimulated:
    """One pattern's run on the plant and what the walk's judges read from it."""

    run: Run
    motion: dict            # trace_motion of the run's table
    verdict: WalkVerdict    # the walk's one verdict
    energy: dict            # joint -> JointEnergy (with actuator FMUs), else empty
    fmu_warnings: list[str]


def cosimulate(s: Setup, pattern: Pattern, specs, work: Path, parameters: dict | None = None,
               torques: dict | None = None, frames_every: int = 0, spill: Path | None = None) -> Cosimulated:
    """The pattern on the PyBullet biped at the scenario's plant settings, driven by the actuator
    FMUs of ``specs`` (sized by ``parameters``, previewing ``torques``) or ideally tracked
    (``specs`` None), and judged: its motion, its verdict and its actuators' energy.  The one
    co-simulation of ``cosim simulate``, the API and the filter's plant stage."""
    p = s.scenario["plant"]
    h = p["time_step"]
    with FmuWarnings() as warnings:
        run = simulate_pattern(s, pattern, specs, time_step=h, output_every=steps_per_sample(p["output_rate"], h),
                               work=work, parameters=parameters, frames_every=frames_every, torques=torques,
                               spill=spill)
    motion = trace_motion(s.body, run.table, s.scenario["evaluation"]["support_polygon"])
    failure = run.result.explain() if not run.result.completed else ""
    verdict = walk_verdict(run.table, motion, run.result.completed, failure, s.run_up)
    # what the walk cost each joint's actuator (the SMA FMUs report their power)
    energy = joint_energy(run.table, {j: spec.instance for j, spec in specs.items()}, s.gait.cycle_time) if specs else {}
    return Cosimulated(run, motion, verdict, energy, warnings.messages)


def run_simulation(scenario, work: Path, xed: float | None = None, xsd: float | None = None,
                   frames: bool = True, spill: Path | None = None) -> Simulated:
    """The simulation of one pattern, with its work files (the URDF) in ``work`` (and its trace
    appended to ``spill`` as it is recorded, if given)."""
    s, pattern, xed, xsd = requested_pattern(scenario, xed, xsd)
    p = scenario["plant"]
    frames_every = steps_per_sample(p["gif_fps"], p["time_step"]) if p["gif"] and frames else 0
    sizing: dict[str, JointSizing] = {}
    parameters, specs, torques = None, None, None
    if p["mode"] == "fmu":
        specs = actuator_specs(scenario["actuators"])  # every mapping checked before anything runs
        sizing, parameters, torques = _sizing(s, pattern, specs)
    sim = cosimulate(s, pattern, specs, work, parameters, torques, frames_every, spill)
    summary = simulation_summary(s, pattern, sim.run, sim.motion, sizing, sim.verdict)
    if specs:
        summary["simulation"]["energy"] = {j: e.as_dict() for j, e in sim.energy.items()}
    summary["simulation"]["fmu_warnings"] = sim.fmu_warnings
    return Simulated(s, pattern, xed, xsd, sim.run, sim.motion, sizing, summary, fmu_columns_of(specs) if specs else {})


class FmuWarnings(logging.Handler):
    """The FMUs' warnings and errors (the cosim.fmu loggers) while the block runs, for the
    summary: the first MAX of them, and how many more there were."""

    MAX = 50

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []
        self.more = 0

    def emit(self, record: logging.LogRecord) -> None:
        if len(self.messages) < self.MAX:
            self.messages.append(f"{record.name.removeprefix('cosim.fmu.')}: {record.getMessage()}")
        else:
            self.more += 1

    def __enter__(self) -> "FmuWarnings":
        self._logger = logging.getLogger("cosim.fmu")
        self._level = self._logger.level
        if not self._logger.isEnabledFor(logging.WARNING):
            self._logger.setLevel(logging.WARNING)
        self._logger.addHandler(self)
        return self

    def __exit__(self, *exc) -> None:
        self._logger.removeHandler(self)
        self._logger.setLevel(self._level)
        if self.more:
            self.messages.append(f"... and {self.more} more")


def simulate(scenario, out: Path, xed: float | None = None, xsd: float | None = None,
             spill: Path | None = None) -> dict:
    """Everything ``cosim pattern`` writes, plus the simulation's trace, figures, URDF and GIF."""
    with tempfile.TemporaryDirectory(prefix="cosim-sim-") as tmp:
        work = Path(tmp)
        sim = run_simulation(scenario, work, xed, xsd, spill=spill)
        _write(out, sim.setup, sim.pattern, sim.xed, sim.xsd, sim.run, sim.motion, sim.sizing, sim.summary,
               work / "biped.urdf", sim.fmu_columns)
    return sim.summary


def _sizing(s: Setup, pattern: Pattern, specs) -> tuple[dict[str, JointSizing], dict | None, dict | None]:
    """The wire actuators sized from the pattern's ideal-tracking torques (when any joint has
    one), and those torques (the drives' torque preview)."""
    if not sizes_wires(s.scenario["actuation"], specs):
        return {}, None, None
    result, torques = pattern_torques(s, pattern)
    if not result.completed:
        raise UserError(f"{s.scenario.source}: the pattern cannot be tracked to size the actuators: "
                        f"{result.explain()}")
    sizing = size_actuators(s, torques, specs)
    return sizing, sized_parameters(sizing, specs), torques


def simulation_summary(s: Setup, pattern: Pattern, run: Run, motion: dict, sizing: dict,
                       verdict: WalkVerdict | None) -> dict:
    t = run.table
    planned = float(pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0])
    walked = float(t["base_x"][-1] - t["base_x"][0]) if len(t["time"]) else 0.0
    start = s.run_up
    verdict = verdict if motion else None
    finite = (lambda v: v if v is not None and np.isfinite(v) else None)
    return {"simulation": {
        "mode": s.scenario["plant"]["mode"], "contact": s.scenario["plant"]["contact"],
        "status": run.result.describe(), "fallen": run.result.fallen,
        "end_time_s": run.result.time, "planned_distance_m": planned, "walked_distance_m": walked,
        "max_abs_torque_Nm": {j: float(np.max(np.abs(t[f"tau_{j}"]))) if len(t["time"]) else None for j in JOINTS},
        # the walk's one verdict (cosim.model.verdict): the windowed margin, the feet's tilt and slip
        "stable": bool(verdict and verdict.stable),
        "verdict_reason": verdict.reason if verdict else run.result.explain(),
        "margin_m": finite(verdict.margin_m) if verdict else None,
        "margin_time_s": finite(verdict.margin_time_s) if verdict else None,
        "min_margin_m": finite(verdict.min_margin_m) if verdict else None,
        "margin_ignores_first_s": start,
        "max_foot_tilt_rad": finite(verdict.max_tilt_rad) if verdict else None,
        "max_foot_slip_m": finite(verdict.max_slip_m) if verdict else None,
        "cop_zmp_rms_single_support_m": cop_zmp_rms(t, motion) if motion else None,
        "actuators": {j: v.as_row() for j, v in sizing.items()},
    }}


def _write(out: Path, s: Setup, pattern, xed, xsd, run: Run, motion: dict, sizing: dict, summary: dict,
           urdf: Path, fmu_columns: dict) -> None:
    table = dict(run.table)
    table.update({k: v for k, v in motion.items()})
    frame = pd.DataFrame(table)
    title = f"{s.scenario['name']}: xed = {xed * 100:.2f} cm, xsd = {xsd * 100:.2f} cm, {summary['simulation']['mode']}"
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(urdf, out / "biped.urdf")
    files.write_csv(out / "simulation.csv", frame, fmu_columns)
    if sizing:
        files.write_csv(out / "actuators.csv", pd.DataFrame([v.as_row() for v in sizing.values()]))
    if len(frame) and motion:  # a run ended before three samples has no motion to draw
        files.write_figure(out / "torques.png", figures.torques_figure(table, JOINTS, title))
        files.write_figure(out / "joints.png", figures.angles_figure(table, JOINTS, title))
        seg_table = {"time": table["time"]}
        ref_legs = segment_orientations(np.zeros_like(table["time"]), {j: table[f"{j}_ref"] for j in JOINTS})
        names = []
        for leg in LEGS:
            for part in ("thigh", "shank", "foot"):
                name = f"{part}_{leg}"
                seg_table[name] = table[f"{name}_theta"]
                seg_table[f"{name}_ref"] = ref_legs[leg][part]
                names.append(name)
        files.write_figure(out / "segments.png", figures.angles_figure(seg_table, names, title))
        if "zmp_x" in table:
            files.write_figure(out / "zmp_simulated.png", figures.zmp_figure(
                table, title + " (simulated)", {"CoP of the contact forces": table["zmp_cop_x"]}))
    if run.frames:
        _write_gif(out / "walk.gif", run.frames, s.scenario["plant"]["gif_fps"])
    write_pattern_outputs(out, s, pattern, xed, xsd, summary)  # ends with summary.json


def _write_gif(path: Path, frames: list, fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]

    def save(tmp: Path) -> None:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)

    files.atomic_write(path, save)


# ---------------------------------------------------------------- watched

def simulate_watched(scenario, out: Path, xed: float | None = None, xsd: float | None = None) -> dict:
    """``simulate`` in a child process this one watches (``filter/isolation.py``): a crash or a
    hang of FMU code ends the run with status ``fmu_crash`` or ``fmu_timeout`` (naming the FMU,
    the instance, the last call and the time), and the trace recorded up to that point is written
    to ``simulation.csv`` with a ``summary.json`` that says so.  The time limit is
    ``filter.candidate_timeout`` (default: 60 s plus 2 s per simulated second)."""
    from .filter.isolation import call_watched, candidate_timeout

    with tempfile.TemporaryDirectory(prefix="cosim-watch-") as tmp:
        spill = Path(tmp) / "trace.csv"
        watched = call_watched(_simulate_spilling, (scenario, out, xed, xsd, spill), candidate_timeout(scenario.data))
        if watched.error is not None:
            raise watched.error
        if watched.status is None:
            return watched.value
        frame = pd.read_csv(spill) if spill.exists() else pd.DataFrame()
    out.mkdir(parents=True, exist_ok=True)
    specs = actuator_specs(scenario["actuators"]) if scenario["plant"]["mode"] == "fmu" else {}
    files.write_csv(out / "simulation.csv", frame, fmu_columns_of(specs))
    end = float(frame["time"].iloc[-1]) if len(frame) else 0.0
    summary = {"simulation": {"mode": scenario["plant"]["mode"], "contact": scenario["plant"]["contact"],
                              "status": watched.status.value, "reason": watched.reason, "fallen": False,
                              "end_time_s": end, "recorded_rows": int(len(frame))},
               "provenance": provenance(scenario.data)}
    files.write_json(out / "summary.json", summary)
    return summary


def _simulate_spilling(scenario, out: Path, xed, xsd, spill: Path) -> dict:
    return simulate(scenario, out, xed, xsd, spill=spill)
