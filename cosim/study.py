"""From a scenario to a pattern and its evaluation: the first stages of the paper's flowchart
(scenario -> body model -> gait -> pattern -> ZMP), and the files ``cosim pattern`` writes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures, outputs
from .body import BodyModel, body_model
from .errors import UserError
from .gait import HumanGait, scale_to_robot, scaled_human_reference, winter_gait
from .kinematics import UnreachableError
from .pattern import Pattern, generate_pattern
from .scenario import Scenario
from .trajectory import GaitParameters, PatternError


@dataclass(frozen=True)
class Setup:
    """What a scenario fixes before (xed, xsd) are chosen."""

    scenario: Scenario
    body: BodyModel
    human: HumanGait
    gait: GaitParameters


def setup(scenario: Scenario) -> Setup:
    body = body_model(scenario["robot"]["height"], scenario["robot"]["mass"])
    human = winter_gait()
    g = scenario["gait"]
    try:
        gait = scale_to_robot(human.normalised, body, g["cycle_time"], g["step_length"],
                              g["double_support_fraction"], g["swing_exponent"], g["human"])
        gait.check()
    except PatternError as exc:
        raise UserError(f"{scenario.source}: gait: {exc}") from None
    return Setup(scenario, body, human, gait)


def pattern_of(s: Setup, xed: float, xsd: float) -> Pattern:
    """The pattern of one candidate; an unreachable or impossible pattern raises PatternError."""
    g = s.scenario["gait"]
    return generate_pattern(s.body, s.gait, xed, xsd, g["cycles"], g["sample_rate"],
                            s.scenario["evaluation"]["support_polygon"])


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def pattern_summary(s: Setup, pattern: Pattern, xed: float, xsd: float, human_ref: dict) -> dict:
    margin, when = pattern.min_margin()
    cols = pattern.columns
    return {
        "scenario": s.scenario.data,
        "xed_m": xed,
        "xsd_m": xsd,
        "min_margin_m": margin,
        "min_margin_time_s": when,
        "stable": bool(margin > 0),
        "gait_parameters": vars(s.gait),
        "human_gait_measured": s.human.as_dict(),
        "rms_from_scaled_human_m": {k: rms(cols[k], human_ref[k]) for k in human_ref},
        "body": {"height_m": s.body.height, "mass_kg": s.body.mass, "leg_length_m": s.body.leg_length,
                 "foot_length_m": s.body.foot_length, "ankle_height_m": s.body.ankle_height,
                 "heel_to_ankle_m": s.body.heel_to_ankle, "ankle_to_toe_m": s.body.ankle_to_toe},
    }


def write_pattern_outputs(out: Path, s: Setup, pattern: Pattern, xed: float, xsd: float,
                          extra_summary: dict | None = None) -> dict:
    """trace.csv, segments.csv, summary.json and the figures, each written atomically."""
    human_ref = scaled_human_reference(pattern.time, s.gait, s.body, s.human)
    summary = pattern_summary(s, pattern, xed, xsd, human_ref)
    summary.update(extra_summary or {})
    title = f"{s.scenario['name']}: xed = {xed * 100:.2f} cm, xsd = {xsd * 100:.2f} cm"
    out.mkdir(parents=True, exist_ok=True)
    outputs.write_csv(out / "trace.csv", pd.DataFrame(pattern.columns))
    outputs.write_csv(out / "segments.csv", s.body.table())
    outputs.write_figure(out / "trajectories.png", figures.trajectories_figure(pattern.columns, human_ref, title))
    outputs.write_figure(out / "zmp.png", figures.zmp_figure(pattern.columns, title))
    outputs.write_json(out / "summary.json", summary)  # last: its presence marks a complete run
    return summary


def requested_pattern(scenario: Scenario, xed: float | None = None, xsd: float | None = None):
    """Setup, pattern, xed and xsd of a command's candidate (the scenario's unless given);
    out-of-range or unreachable candidates are a UserError naming them."""
    s = setup(scenario)
    xed = scenario.xed if xed is None else xed
    xsd = scenario.xsd if xsd is None else xsd
    half = scenario["gait"]["step_length"] / 2
    for name, value in (("--xed", xed), ("--xsd", xsd)):
        if not 0 <= value <= half:
            raise UserError(f"{name} {value} m: must lie within [0, Ds/2 = {half:g} m]")
    try:
        pattern = pattern_of(s, xed, xsd)
    except (UnreachableError, PatternError) as exc:
        raise UserError(f"{scenario.source}: pattern (xed={xed}, xsd={xsd}): {exc}") from None
    return s, pattern, xed, xsd


def run_pattern(scenario: Scenario, out: Path, xed: float | None = None, xsd: float | None = None) -> dict:
    s, pattern, xed, xsd = requested_pattern(scenario, xed, xsd)
    return write_pattern_outputs(out, s, pattern, xed, xsd)
