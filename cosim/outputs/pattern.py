"""The files ``cosim pattern`` writes (and every command that includes a pattern's outputs):
trace.csv, segments.csv, summary.json, trajectories.png and zmp.png, each written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..model.gait import scaled_human_reference
from ..model.pattern import Pattern
from ..model.setup import Setup
from ..model.verdict import margin_holds
from . import figures
from . import files as outputs
from .provenance import provenance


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
        "stable": margin_holds(margin),  # the one verdict's margin rule (cosim.model.verdict)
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
    summary["provenance"] = provenance(s.scenario.data)
    title = f"{s.scenario['name']}: xed = {xed * 100:.2f} cm, xsd = {xsd * 100:.2f} cm"
    out.mkdir(parents=True, exist_ok=True)
    outputs.write_csv(out / "trace.csv", pd.DataFrame(pattern.columns))
    outputs.write_csv(out / "segments.csv", s.body.table())
    outputs.write_figure(out / "trajectories.png", figures.trajectories_figure(pattern.columns, human_ref, title))
    outputs.write_figure(out / "zmp.png", figures.zmp_figure(pattern.columns, title))
    outputs.write_json(out / "summary.json", summary)  # last: its presence marks a complete run
    return summary
