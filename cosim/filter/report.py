"""What ``cosim run`` writes: surface.csv and surface.png (Fig 7), summary.json, actuators.csv,
and the best candidate's folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..model.body import JOINTS
from ..outputs import figures, files
from ..outputs.pattern import write_pattern_outputs
from ..outputs.provenance import provenance
from ..scenario import Scenario
from .candidate import STAGES, SURFACE_COLUMNS, CandidateDetail, CandidateResult, Status, context_for, \
    evaluate_candidate
from .sweep import absolute_fmus


def surface_table(results: list[CandidateResult]) -> pd.DataFrame:
    frame = pd.DataFrame([r.row() for r in results], columns=SURFACE_COLUMNS)
    return frame.sort_values(["xed_m", "xsd_m"]).reset_index(drop=True)


def best_of(results: list[CandidateResult]) -> CandidateResult | None:
    stable = [r for r in results if r.status is Status.STABLE]
    if not stable:
        return None
    # the largest real margin; ties go to the first on the grid (deterministic)
    return max(sorted(stable, key=lambda r: (r.xed_m, r.xsd_m)), key=lambda r: r.margin_real_m)


# statuses of candidates that reached the actuators (past the plan and ideal tracking)
AT_ACTUATORS = (Status.STABLE, Status.UNSTABLE_REAL, Status.FALLEN, Status.SIZING_FAILED, Status.FMU_ERROR,
                Status.FMU_CRASH, Status.FMU_TIMEOUT)


def write_filter_outputs(scenario: Scenario, out: Path, results: list[CandidateResult],
                         best_detail: CandidateDetail | None = None) -> dict:
    """The filter's outputs; ``best_detail`` is the best candidate's detail when the sweep kept it
    (otherwise, after a resume, the best candidate is evaluated again)."""
    surface = surface_table(results)
    files.write_csv(out / "surface.csv", surface)
    files.write_figure(out / "surface.png", figures.surface_figure(surface, scenario["name"]))
    best = best_of(results)
    counts = {status.value: int((surface["status"] == status.value).sum()) for status in Status}
    timing = {k: float(sum(r.timing.get(k, 0.0) for r in results)) for k in STAGES}
    judged = sum(counts[s.value] for s in (Status.UNSTABLE_REAL, Status.FALLEN, Status.UNSTABLE_PATTERN))
    failed = sum(counts[s.value] for s in (Status.FMU_ERROR, Status.FMU_CRASH, Status.FMU_TIMEOUT, Status.ERROR))
    verdict = "ok" if best else ("failed" if failed and not sum(counts[s.value] for s in (Status.UNSTABLE_REAL,
                                                                                          Status.FALLEN)) else "too_fast")
    data = absolute_fmus(scenario.data)
    ctx = context_for(data, scenario.source)  # the judge the sweep's candidates had, and the best's setup
    summary = {"scenario": scenario.data, "provenance": provenance(scenario.data), "candidates": len(results),
               "real_trajectory": ctx.real_trajectory, "counts": counts, "cpu_time_s": timing,
               "verdict": verdict, "best": None}
    if best is None:
        if verdict == "failed":
            summary["message"] = (f"no candidate that reached the actuators could be evaluated: {failed} failed "
                                  f"({counts['fmu_error']} fmu_error, {counts['fmu_crash']} fmu_crash, "
                                  f"{counts['fmu_timeout']} fmu_timeout, {counts['error']} error), "
                                  f"{judged} judged before them")
        elif not sum(counts[s.value] for s in AT_ACTUATORS):
            # nothing reached the actuators: the gait itself, not the actuators, is what fails
            summary["message"] = (f"no stable pattern: no candidate of this gait at Tc = "
                                  f"{scenario['gait']['cycle_time']:g} s is stable in its plan and in ideal tracking, "
                                  "so the actuators were never reached (change the gait; `cosim design` searches it)")
        else:
            summary["message"] = (f"no stable pattern: the cycle time Tc = {scenario['gait']['cycle_time']:g} s is "
                                  "too short for these actuators")
        files.write_json(out / "summary.json", summary)
        return summary
    if best_detail is None:
        best_detail = evaluate_candidate(data, scenario.source, best.xed_m, best.xsd_m, keep_detail=True).detail
    s = ctx.setup
    sizing = best_detail.sizing
    if sizing:
        files.write_csv(out / "actuators.csv", pd.DataFrame([v.as_row() for v in sizing.values()]))
    summary["best"] = best.row()
    summary["actuators"] = {j: v.as_row() for j, v in sizing.items()}
    _write_best(out / "best", s, best, best_detail, summary)
    files.write_json(out / "summary.json", summary)
    return summary


def _write_best(folder: Path, s, best: CandidateResult, d: CandidateDetail, summary: dict) -> None:
    pattern = d.pattern
    xed, xsd = best.xed_m, best.xsd_m
    title = f"{s.scenario['name']}: best xed = {xed * 100:.1f} cm, xsd = {xsd * 100:.1f} cm"
    folder.mkdir(parents=True, exist_ok=True)
    torques = d.torques
    if d.real_motion is not None:
        real, motion = d.real_joints, d.real_motion
        table = {"time": pattern.time}
        for j in JOINTS:
            table[f"{j}_ref"] = pattern.columns[j]
            table[j] = real[j]
            table[f"tau_{j}"] = np.interp(pattern.time, torques["time"], torques[f"tau_{j}"])
        for key in ("zmp_x", "support_min_x", "support_max_x", "margin", "hip_x", "hip_y", "contact_r", "contact_l",
                    "lowest_sole_y"):
            table[key] = motion[key]
        files.write_csv(folder / "real.csv", pd.DataFrame(table))
        files.write_figure(folder / "joints.png", figures.angles_figure(table, JOINTS, title + " (real vs reference)"))
        files.write_figure(folder / "zmp_real.png", figures.zmp_figure(motion, title + " (real motion)"))
    elif d.run is not None:
        from ..actuation.spec import actuator_specs
        from ..outputs.columns import fmu_columns_of

        files.write_csv(folder / "simulation.csv", pd.DataFrame(d.run.table),
                        fmu_columns_of(actuator_specs(s.scenario["actuators"])))
    # the ideal-tracking torques, or the walk's own where the co-simulation ran without them
    # (candidate._evaluate: no wire to size)
    measured = "(co-simulation)" if d.run is not None and torques is d.run.table else "(ideal tracking)"
    files.write_figure(folder / "torques.png", figures.torques_figure(torques, JOINTS, f"{title} {measured}"))
    write_pattern_outputs(folder, s, pattern, xed, xsd, {"filter": summary["best"]})
