"""The runs the commands and the filter make of a pattern on the biped: the co-simulation with
the actuator FMUs (or ideal tracking), and the ideal-tracking run that gives the torques a
pattern needs."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..actuation.spec import ActuatorSpec
from ..model.body import JOINTS
from ..model.pattern import Pattern
from ..model.setup import Setup
from ..plant.biped import BipedPlant, PlantSettings
from ..plant.contact import ContactParameters
from .algorithm import Master, RunResult
from .drives import FmuDrive, IdealTracking, WarmupFixture
from .observers import FrameRecorder, TorqueRecorder, TraceRecorder
from .reference import Reference
from .wiring import build_actuators, communication_ratio

WARMUP = 2.0  # s the drives warm the wires with the robot held in its start pose
# PyBullet's solver iterations.  Ideal tracking puts six position motors into the solver's
# problem beside the contacts: fewer than 100 let planned-stable patterns fall.  Runs driven by the
# actuators' torques leave it the contacts alone: on paper_dc's walk (K_d 0.1), 10, 20, 30, 50 and 100
# iterations all stay within 0.07 % of each joint's range of the walk at 400 (measured; 20 costs
# 0.65 of 100's wall time)
TORQUE_SOLVER_ITERATIONS = 100  # ideal-tracking runs (the torques, plant.mode ideal)
DRIVE_SOLVER_ITERATIONS = 20    # runs driven by the actuator FMUs


def steps_per_sample(rate: float, time_step: float) -> int:
    """Physics steps between two samples of something recorded at ``rate`` (Hz)."""
    return max(1, int(round(1.0 / (rate * time_step))))


def plant_settings(scenario, time_step: float | None = None, ideal: bool = False) -> PlantSettings:
    """The scenario's plant, for a run driven by the actuators or ideally tracked (``ideal``)."""
    p = scenario["plant"]
    contact = ContactParameters(**{k: v for k, v in p["paper_contact"].items() if v is not None})
    return PlantSettings(time_step=time_step or p["time_step"], contact=p["contact"], paper_contact=contact,
                         solver_iterations=TORQUE_SOLVER_ITERATIONS if ideal else DRIVE_SOLVER_ITERATIONS)


@dataclass
class Run:
    result: RunResult
    table: dict[str, np.ndarray]
    frames: list


def simulate_pattern(s: Setup, pattern: Pattern, specs: dict[str, ActuatorSpec] | None, *, time_step: float,
                     output_every: int, work: Path, parameters: dict | None = None, frames_every: int = 0,
                     communication_step: float | None = None, warmup: float = WARMUP,
                     torques: dict[str, np.ndarray] | None = None, stand: float = 0.0,
                     spill: Path | None = None) -> Run:
    """One run of ``pattern`` on the biped: driven by the actuators of ``specs`` (with the sizing's
    start values ``parameters``, and the ideal-tracking ``torques`` for drives that preview the
    torque), or ideally tracked when ``specs`` is None; after ``stand`` seconds of standing in the
    start pose (``Reference.standing_first``), if any; the trace also appended to ``spill`` as it is
    recorded (``TraceRecorder``), if given."""
    settings = plant_settings(s.scenario, time_step, ideal=specs is None)
    reference = Reference.from_pattern(pattern, time_step, torques)
    if stand > 0:
        reference = reference.standing_first(stand)
    manipulators = []
    if specs is None:
        drive = IdealTracking(reference)
    else:
        ratio = communication_ratio(time_step, communication_step or s.scenario["plant"]["communication_step"])
        drive = FmuDrive(reference, build_actuators(specs, parameters, max_step=min(1e-3, time_step * ratio)), ratio,
                         s.scenario["plant"]["coupling"])
        manipulators.append(WarmupFixture(warmup))
    plant = BipedPlant(s.body, settings, work / "biped.urdf")
    recorder = TraceRecorder(output_every, spill)
    observers = [recorder]
    frames = FrameRecorder(frames_every) if frames_every else None
    if frames:
        observers.append(frames)
    master = Master(plant, reference, drive, observers, manipulators)
    try:
        result = master.run()
    finally:
        master.close()
    return Run(result, recorder.table(), frames.frames if frames else [])


def pattern_torques(s: Setup, pattern: Pattern) -> tuple[RunResult, dict[str, np.ndarray]]:
    """The torques the pattern needs: the plant's ideal-tracking mode at ``filter.torque_time_step``.
    Returns the run's result and a table: time, ``tau_<joint>`` and ``<joint>_ref``."""
    h = s.scenario["filter"]["torque_time_step"]
    settings = plant_settings(s.scenario, h, ideal=True)
    reference = Reference.from_pattern(pattern, h)
    recorder = TorqueRecorder()
    with tempfile.TemporaryDirectory(prefix="cosim-torques-") as tmp:
        master = Master(BipedPlant(s.body, settings, Path(tmp) / "biped.urdf"), reference, IdealTracking(reference),
                        [recorder])
        try:
            result = master.run()
        finally:
            master.close()
    torques = recorder.torques()
    table = {"time": reference.time[:len(torques)]}  # recorded from step 0, the start pose
    for i, j in enumerate(JOINTS):
        table[f"tau_{j}"] = torques[:, i]
        table[f"{j}_ref"] = reference.q[:len(torques), i]
    return result, table


@dataclass(frozen=True)
class SizedActuators:
    """What a lockstep run of a pattern on the scenario's actuators needs."""

    specs: dict[str, ActuatorSpec]
    torques: dict[str, np.ndarray]         # the ideal-tracking table (``pattern_torques``)
    parameters: dict[str, dict[str, float]]  # the sizing's FMU start values per joint


def sized_actuators(s: Setup, pattern: Pattern) -> SizedActuators:
    """The scenario's actuators sized for ``pattern`` as the filter sizes them (its torque and
    sizing stages, without their verdicts: a failure raises)."""
    from ..actuation.sizing import size_actuators, sized_parameters
    from ..actuation.spec import actuator_specs

    specs = actuator_specs(s.scenario["actuators"])
    _, table = pattern_torques(s, pattern)
    return SizedActuators(specs, table, sized_parameters(size_actuators(s, table, specs), specs))
