"""The dynamic half: a pattern on the PyBullet biped, ideally tracked or driven by the actuator
FMUs, and what ``cosim simulate`` writes.  Flow: scenario -> setup -> pattern -> (ideal run ->
sizing) -> co-simulation -> real motion -> outputs."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures, outputs
from .body import LEGS, SEGMENT_NAMES, BodyModel
from .errors import UserError
from .fmu import open_fmu
from .kinematics import (foot_com_local, foot_point, heel_local, segment_orientations,
                         segment_positions, toe_local)
from .master import (FrameRecorder, Master, Reference, RunResult, TorqueRecorder, TraceRecorder, build_actuators,
                     communication_ratio)
from .pattern import Pattern
from .plant.biped import JOINTS, BipedPlant, PlantSettings
from .plant.contact import ContactParameters
from .sizing import JointSizing, Material, size_joint, sustained_torque
from .study import Setup, requested_pattern, write_pattern_outputs
from .zmp import GRAVITY, second_derivative, stability_margin, zmp_x

SETTLE = 0.05  # s: the robot settling onto its feet from the pattern's start pose


def steps_per_sample(rate: float, time_step: float) -> int:
    """Physics steps between two samples of something recorded at ``rate`` (Hz)."""
    return max(1, int(round(1.0 / (rate * time_step))))


def run_up(gait) -> float:
    """Start of the window in which a real motion's margin counts: the actuators start at rest in
    the pattern's first pose while the pattern starts mid-stride, so its first double support is
    their run-up (and the first SETTLE seconds the robot's settling)."""
    return max(SETTLE, gait.double_support_time)
WARMUP = 2.0  # s the drives warm the wires with the robot held in its start pose
CONTACT_THRESHOLD = 0.02  # of the weight: a foot carrying less is not in contact


def plant_settings(scenario, time_step: float | None = None) -> PlantSettings:
    p = scenario["plant"]
    contact = ContactParameters(**{k: v for k, v in p["paper_contact"].items() if v is not None})
    return PlantSettings(time_step=time_step or p["time_step"], contact=p["contact"], paper_contact=contact)


def joint_load_inertia(body: BodyModel) -> dict[str, float]:
    """Eq 12's I_e per joint: the inertia about the joint of the segments it turns, standing
    straight -- the larger of the two sides, because a leg joint turns its distal segments in
    swing and the rest of the body in stance (with only the foot's inertia, a stance ankle would
    shake the whole body at the foot's own, much higher, frequency)."""
    zero = np.zeros(1)
    legs = {leg: {"thigh": zero, "shank": zero, "foot": zero} for leg in LEGS}
    pos = segment_positions(body, np.array([[0.0], [body.standing_hip_height]]), zero, legs)
    com = {n: pos[n][:, 0] for n in SEGMENT_NAMES}
    out = {}
    for leg in LEGS:
        distal_of = {"hip": ("thigh", "shank", "foot"), "knee": ("shank", "foot"), "ankle": ("foot",)}
        where = {"hip": np.array([0.0, body.standing_hip_height]), "knee": pos[f"knee_{leg}"][:, 0],
                 "ankle": pos[f"ankle_{leg}"][:, 0]}
        for joint, parts in distal_of.items():
            distal = {f"{p}_{leg}" for p in parts}
            sides = [0.0, 0.0]
            for name in SEGMENT_NAMES:
                seg = body.segments[name]
                inertia = seg.inertia + seg.mass * float(np.sum((com[name] - where[joint]) ** 2))
                sides[name in distal] += inertia
            out[f"{joint}_{leg}"] = max(sides)
    return out


# ---------------------------------------------------------------- runs

@dataclass
class Run:
    result: RunResult
    table: dict[str, np.ndarray]
    frames: list


def simulate_pattern(s: Setup, pattern: Pattern, *, mode: str, time_step: float, output_every: int,
                     work: Path, parameters: dict | None = None, frames_every: int = 0,
                     communication_step: float | None = None, warmup: float = WARMUP) -> Run:
    """One run of ``pattern`` on the biped; ``mode`` "ideal" (position control) or "fmu"."""
    settings = plant_settings(s.scenario, time_step)
    reference = Reference.from_pattern(pattern, time_step)
    actuators = None
    ratio = 1
    if mode == "fmu":
        ratio = communication_ratio(time_step, communication_step or s.scenario["plant"]["communication_step"])
        actuators = build_actuators(s.scenario["actuators"], parameters, max_step=min(1e-3, time_step * ratio))
    plant = BipedPlant(s.body, settings, work / "biped.urdf")
    recorder = TraceRecorder(output_every)
    observers = [recorder]
    frames = FrameRecorder(frames_every) if frames_every else None
    if frames:
        observers.append(frames)
    master = Master(plant, reference, actuators, ratio, observers, warmup=warmup if mode == "fmu" else 0.0)
    try:
        result = master.run()
    finally:
        master.close()
    return Run(result, recorder.table(), frames.frames if frames else [])


TORQUE_SOLVER_ITERATIONS = 100  # ideal-tracking runs for the torques (fewer let planned-stable patterns fall)


def pattern_torques(s: Setup, pattern: Pattern) -> tuple[RunResult, dict[str, np.ndarray]]:
    """The torques the pattern needs: the plant's ideal-tracking mode at ``filter.torque_time_step``.
    Returns the run's result and a table: time, ``tau_<joint>`` and ``<joint>_ref``."""
    h = s.scenario["filter"]["torque_time_step"]
    settings = replace(plant_settings(s.scenario, h), solver_iterations=TORQUE_SOLVER_ITERATIONS)
    reference = Reference.from_pattern(pattern, h)
    recorder = TorqueRecorder()
    with tempfile.TemporaryDirectory(prefix="cosim-torques-") as tmp:
        master = Master(BipedPlant(s.body, settings, Path(tmp) / "biped.urdf"), reference, None, 1, [recorder])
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


def sma_joints(entries: dict) -> dict[str, dict[str, float]]:
    """Joints whose FMU models an SMA wire (it has a wire diameter ``d``: the SMA joint, or the
    paper's lag model, whose time constant Eq 17 takes from d), with its parameter starts."""
    found = {}
    for joint in JOINTS:
        interface = open_fmu(entries[joint]["fmu"])
        params = {n: float(v.start) for n, v in interface.variables.items()
                  if v.causality == "parameter" and v.start is not None and v.is_real}
        if "d" in params:
            found[joint] = params
    return found


def size_actuators(s: Setup, table: dict[str, np.ndarray], joints: dict[str, dict[str, float]]) -> dict[str, JointSizing]:
    a = s.scenario["actuation"]
    inertia = joint_load_inertia(s.body)
    sizing = {}
    for joint, params in joints.items():
        dt = float(table["time"][1] - table["time"][0])
        sizing[joint] = size_joint(
            # the run-up (first double support) is left out: the landing from the start pose
            joint, sustained_torque(table[f"tau_{joint}"], dt, settle=run_up(s.gait)), table[f"{joint}_ref"],
            inertia[joint],
            max_stress=a["max_stress"],
            pulley_radius=a["pulley_radius"], max_strain=a["max_strain"], diameters=a["wire_diameters"],
            max_wires=a["max_wires"], max_voltage=a["max_voltage"], overdrive=a["overdrive"],
            material=Material.from_parameters(params))
    return sizing


def sized_parameters(sizing: dict[str, JointSizing], joints: dict[str, dict[str, float]], pulley_radius: float):
    """FMU start values per joint from the sizing (only parameters the FMU has)."""
    out = {}
    for joint, js in sizing.items():
        params = js.fmu_parameters(Material.from_parameters(joints[joint]))
        params["r_p"] = pulley_radius
        out[joint] = params  # each FMU takes the ones it has
    return out


# ---------------------------------------------------------------- the real motion

def real_motion(body: BodyModel, table: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Kinematic ZMP (Eq 6) of the simulated motion, its support polygon from the feet that carry
    load, the margin, and the segment orientations."""
    t = table["time"]
    out = {}
    if len(t) < 3:
        return out
    dt = float(t[1] - t[0])
    trunk = table["trunk_pitch"]
    legs = segment_orientations(trunk, {j: table[j] for j in JOINTS})
    theta = {"trunk": trunk}
    for leg in LEGS:
        for part in ("thigh", "shank", "foot"):
            theta[f"{part}_{leg}"] = legs[leg][part]
    x = np.stack([table[f"{n}_x"] for n in SEGMENT_NAMES])
    y = np.stack([table[f"{n}_y"] for n in SEGMENT_NAMES])
    th = np.stack([theta[n] for n in SEGMENT_NAMES])
    zmp = zmp_x(body.masses(), body.inertias(), x, y, second_derivative(x, dt), second_derivative(y, dt),
                second_derivative(th, dt))
    lo = np.full_like(t, np.inf)
    hi = np.full_like(t, -np.inf)
    weight = body.mass * GRAVITY
    for leg in LEGS:
        pitch = theta[f"foot_{leg}"]
        com = np.stack([table[f"foot_{leg}_x"], table[f"foot_{leg}_y"]])
        c_local = foot_com_local(body)
        ankle = com - (foot_point(np.zeros_like(com), pitch, c_local))
        heel = foot_point(ankle, pitch, heel_local(body))[0]
        toe = foot_point(ankle, pitch, toe_local(body))[0]
        on = table[f"contact_{leg}_fy"] > CONTACT_THRESHOLD * weight
        lo = np.where(on, np.minimum(lo, np.minimum(heel, toe)), lo)
        hi = np.where(on, np.maximum(hi, np.maximum(heel, toe)), hi)
        out[f"contact_{leg}"] = on.astype(float)
    out["zmp_x"] = zmp
    out["support_min_x"], out["support_max_x"] = lo, hi
    out["margin"] = stability_margin(zmp, lo, hi)
    for name, values in theta.items():
        out[f"{name}_theta"] = values
    return out


def single_support(table: dict, motion: dict) -> np.ndarray:
    return (motion["contact_r"] + motion["contact_l"]) == 1


def cop_zmp_rms(table: dict, motion: dict, trim: int = 2) -> float:
    """RMS of CoP minus kinematic ZMP over single support (samples next to a contact change and the
    ends of the run are left out: the finite differences straddle the impact there)."""
    ss = single_support(table, motion)
    keep = ss.copy()
    change = np.flatnonzero(np.diff(ss.astype(int)) != 0)
    for k in change:
        keep[max(0, k - trim):k + trim + 2] = False
    keep[:trim] = keep[-trim:] = False
    d = table["zmp_cop_x"][keep] - motion["zmp_x"][keep]
    return float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")


# ---------------------------------------------------------------- cosim simulate

def simulate(scenario, out: Path, xed: float | None = None, xsd: float | None = None) -> dict:
    """Everything ``cosim pattern`` writes, plus the simulation's trace, figures, URDF and GIF."""
    s, pattern, xed, xsd = requested_pattern(scenario, xed, xsd)
    p = scenario["plant"]
    h = p["time_step"]
    every = steps_per_sample(p["output_rate"], h)
    frames_every = steps_per_sample(p["gif_fps"], h) if p["gif"] else 0
    sizing: dict[str, JointSizing] = {}
    with tempfile.TemporaryDirectory(prefix="cosim-sim-") as tmp:
        work = Path(tmp)
        parameters = None
        if p["mode"] == "fmu":
            build_actuators(scenario["actuators"])  # check every mapping before anything runs
            joints = sma_joints(scenario["actuators"]) if scenario["actuation"]["sizing"] == "auto" else {}
            if joints:
                result, torques = pattern_torques(s, pattern)
                if not result.completed:
                    raise UserError(f"{scenario.source}: the pattern cannot be tracked to size the actuators: "
                                    f"{result.status} at t = {result.time:.3f} s")
                sizing = size_actuators(s, torques, joints)
                parameters = sized_parameters(sizing, joints, scenario["actuation"]["pulley_radius"])
        run = simulate_pattern(s, pattern, mode=p["mode"], time_step=h, output_every=every, work=work,
                               parameters=parameters, frames_every=frames_every)
        motion = real_motion(s.body, run.table)
        summary = simulation_summary(s, pattern, run, motion, sizing)
        _write(out, s, pattern, xed, xsd, run, motion, sizing, summary, work / "biped.urdf")
    return summary


def simulation_summary(s: Setup, pattern: Pattern, run: Run, motion: dict, sizing: dict) -> dict:
    t = run.table
    planned = float(pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0])
    walked = float(t["base_x"][-1] - t["base_x"][0]) if len(t["time"]) else 0.0
    margin = motion.get("margin", np.array([np.nan]))
    start = run_up(s.gait)
    finite = np.isfinite(margin) & (t["time"][:len(margin)] >= start) if len(t["time"]) else np.isfinite(margin)
    i = int(np.argmin(np.where(finite, margin, np.inf))) if finite.any() else 0
    return {"simulation": {
        "mode": s.scenario["plant"]["mode"], "contact": s.scenario["plant"]["contact"],
        "status": run.result.status, "fallen": run.result.status.startswith("fallen"),
        "end_time_s": run.result.time, "planned_distance_m": planned, "walked_distance_m": walked,
        "max_abs_torque_Nm": {j: float(np.max(np.abs(t[f"tau_{j}"]))) if len(t["time"]) else None for j in JOINTS},
        "min_margin_m": float(margin[i]) if finite.any() else None,
        "margin_ignores_first_s": start,
        "min_margin_time_s": float(t["time"][i]) if finite.any() else None,
        "stable": bool(finite.any() and margin[finite].min() > 0 and run.result.completed),
        "cop_zmp_rms_single_support_m": cop_zmp_rms(t, motion) if motion else None,
        "actuators": {j: v.as_row() for j, v in sizing.items()},
    }}


def _write(out: Path, s: Setup, pattern, xed, xsd, run: Run, motion: dict, sizing: dict, summary: dict,
           urdf: Path) -> None:
    table = dict(run.table)
    table.update({k: v for k, v in motion.items()})
    frame = pd.DataFrame(table)
    title = f"{s.scenario['name']}: xed = {xed * 100:.2f} cm, xsd = {xsd * 100:.2f} cm, {summary['simulation']['mode']}"
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(urdf, out / "biped.urdf")
    outputs.write_csv(out / "simulation.csv", frame)
    if sizing:
        outputs.write_csv(out / "actuators.csv", pd.DataFrame([v.as_row() for v in sizing.values()]))
    if len(frame):
        outputs.write_figure(out / "torques.png", figures.torques_figure(table, JOINTS, title))
        outputs.write_figure(out / "joints.png", figures.angles_figure(table, JOINTS, title))
        seg_table = {"time": table["time"]}
        ref_legs = segment_orientations(np.zeros_like(table["time"]), {j: table[f"{j}_ref"] for j in JOINTS})
        names = []
        for leg in LEGS:
            for part in ("thigh", "shank", "foot"):
                name = f"{part}_{leg}"
                seg_table[name] = table[f"{name}_theta"]
                seg_table[f"{name}_ref"] = ref_legs[leg][part]
                names.append(name)
        outputs.write_figure(out / "segments.png", figures.angles_figure(seg_table, names, title))
        if "zmp_x" in table:
            outputs.write_figure(out / "zmp_simulated.png", figures.zmp_figure(
                table, title + " (simulated)", {"CoP of the contact forces": table["zmp_cop_x"]}))
    if run.frames:
        _write_gif(out / "walk.gif", run.frames, s.scenario["plant"]["gif_fps"])
    write_pattern_outputs(out, s, pattern, xed, xsd, summary)  # ends with summary.json


def _write_gif(path: Path, frames: list, fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]

    def save(tmp: Path) -> None:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)

    outputs.atomic_write(path, save)
