"""The DC motors' rock back at lift-off: the plant's sway, the fast path, and its construction.

On flat feet the full co-simulation's robot on the DC motors rocks back onto the front heel as the
rear foot lifts ([the judges](../docs/judges.md), "The DC motors' rock back at lift-off"): the
stance sways on its joints, whose K_d damps the swing mode, not the stance's.  For each candidate
named (walks the fast path once passed and the co-simulation rejects) this runs the full
co-simulation (``cosim simulate``, the walk's one verdict) and reads its sway about its worst
moment; the fast path (``cosim run``'s candidate); and the fast path's construction
(``model/real_motion.py``) on the co-simulation's own joint angles: where the construction on the
plant's joints keeps the ZMP inside, the rigid construction cannot see the rock from the joints
alone.  It also gives the RMS difference of the fast path's joint angles from the co-simulation's,
beside the plan's: how near the fast path's one-joint loads come to the plant's joints, and the
fast path's chain (``filter.real_trajectory: chain``, the actuators on one chain) on the same walk.
A second table runs the same on the walks where the one-joint fast path and the co-simulation
disagreed on the agreement matrix (``DISAGREED``): where the construction on the plant's own joints
agrees with the plant, the fast path's miss is its joints', not its construction's.

Writes ``docs/results/dc_rock_back.md`` (its header names this command, the commit, the date and
the machine).  Asserts nothing (a benchmark).

    python benchmarks/dc_rock_back.py [--page docs/results/dc_rock_back.md] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from agreement import gait_overrides
from compare import git_commit, provenance_line, write_page
from joint_give import fast_run

ROOT = Path(__file__).resolve().parents[1]
# (Tc s, double support, xed m, xsd m) on 6 cm flat steps from rest: DC false stables of the matrix before
# the fast path's coupled loads took the plant's joint damping (docs/judges.md)
SWAY = 0.5  # s: the window the plant's sway is read over (two of its periods, about 0.24 s each)
CASES = [(6.0, 0.2, 0.015, 0.015), (12.0, 0.3, 0.015, 0.015), (3.0, 0.2, 0.0, 0.015), (6.0, 0.3, 0.03, 0.015)]
# the DC motors' disagreements of the one-joint fast path with the co-simulation on the agreement
# matrix (docs/results/agreement.md, its fast path at 2543afd)
DISAGREED = [(3.0, 0.2, 0.0, 0.0), (3.0, 0.2, 0.015, 0.0), (3.0, 0.3, 0.0, 0.0), (3.0, 0.3, 0.015, 0.0),
             (6.0, 0.3, 0.03, 0.0), (12.0, 0.2, 0.0, 0.015), (12.0, 0.2, 0.015, 0.015), (20.0, 0.3, 0.03, 0.015)]


def measure(tc: float, dsf: float, xed: float, xsd: float) -> dict:
    from cosim.model.body import JOINTS
    from cosim.model.real_motion import real_motion_from_joints
    from cosim.model.setup import pattern_of, setup
    from cosim.model.verdict import windowed_margin
    from cosim.pipeline import run_simulation
    from cosim.scenario import load

    sc = load(ROOT / "scenarios" / "paper_dc.yaml", gait_overrides(tc, 0.06, dsf, "flat", 2) +
              ["filter.real_trajectory=standalone"])  # the fast path one joint at a time; the chain below
    s = setup(sc)
    pattern = pattern_of(s, xed, xsd)
    with tempfile.TemporaryDirectory(prefix="cosim-rock-") as tmp:
        sim = run_simulation(sc, Path(tmp), xed, xsd, frames=False)
    plant = sim.summary["simulation"]
    table = sim.run.table
    joints = {j: np.interp(pattern.time, table["time"], table[j]) for j in JOINTS}
    rebuilt = real_motion_from_joints(s.body, pattern.time, joints, float(pattern.columns["hip_x"][0]),
                                      s.gait.double_support_time, sc["evaluation"]["support_polygon"]).columns
    on_plant, when = windowed_margin(pattern.time, rebuilt["zmp_x"], rebuilt["support_min_x"], rebuilt["support_max_x"],
                                     s.run_up, rebuilt["evaluated"], "the construction's ZMP (Eq 6)")
    nan = float("nan")
    at = nan if plant["margin_time_s"] is None else plant["margin_time_s"]
    # the plant's sway about its worst moment: the trunk's pitch and the ZMP (the contact forces'
    # CoP) from peak to peak over a window of SWAY seconds centred there
    near = np.abs(np.asarray(table["time"]) - at) <= SWAY / 2
    sway = ((float(np.degrees(np.ptp(np.asarray(table["trunk_pitch"])[near]))),
             float(np.nanmax(table["zmp_cop_x"][near]) - np.nanmin(table["zmp_cop_x"][near])))
            if near.any() else (nan, nan))
    *_, detail, fast, verdict = fast_run(sc, xed, xsd)  # the fast path's own real joints and verdict
    from cosim.filter import absolute_fmus, evaluate_candidate
    chained = load(ROOT / "scenarios" / "paper_dc.yaml", gait_overrides(tc, 0.06, dsf, "flat", 2) +
                   ["filter.real_trajectory=chain"])
    chain = evaluate_candidate(absolute_fmus(chained.data), chained.source, xed, xsd)
    seen = detail.real_joints or {}
    rms = (lambda a, b: float(np.degrees(np.sqrt(np.mean((a - b) ** 2)))))
    return {"case": (tc, dsf, xed, xsd), "plant": plant["verdict_reason"] or "stable",
            "plant_margin": nan if plant["margin_m"] is None else plant["margin_m"],
            "plant_time": at, "sway": sway,
            "fast": verdict.split(": ")[0],
            "fast_margin": fast.margin_real_m,
            "chain": chain.status.value, "chain_margin": chain.margin_real_m,
            "rebuilt_margin": on_plant, "rebuilt_time": when,
            "fast_rms": max(rms(seen[j], joints[j]) for j in JOINTS) if seen else nan,
            "plan_rms": max(rms(pattern.columns[j], joints[j]) for j in JOINTS)}


def _measured(case: tuple) -> dict:
    return measure(*case)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "results" / "dc_rock_back.md")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    lines = ["# The DC motors' rock back at lift-off, and the fast path's construction", "",
             provenance_line("python benchmarks/dc_rock_back.py", f"commit {git_commit()}"), "",
             "The DC motors (`scenarios/paper_dc.yaml`) on 6 cm flat steps from rest, 2 steps. Per candidate: the "
             "full co-simulation's verdict and windowed margin (and its time); the fast path's verdict and margin, one "
             "joint at a time (`filter.real_trajectory: standalone`); "
             "the fast path's construction run on the co-simulation's own joint angles (its windowed margin and "
             "time); the largest, over the joints, RMS difference from the co-simulation's joint angles of the "
             "fast path's and of the plan's; the co-simulation's sway about its worst moment: its trunk's pitch and "
             f"its ZMP (the contact forces' CoP) from peak to peak over the {SWAY:g} s centred there; the fast path's "
             "chain (`filter.real_trajectory: chain`, the default on these flat feet: [the judges](../judges.md#the-chain)), "
             "its status and margin. "
             "Margins in mm.", "",
             ]
    for title, cases in (("", CASES), ("## Where the one-joint fast path and the co-simulation disagreed", DISAGREED)):
        if title:
            lines += ["", title, "", "The DC motors' disagreements of the one-joint fast path with the full co-simulation "
                      "on [the judges against each other](agreement.md) (`DISAGREED`), measured as above.", ""]
        lines += ["| Tc (s) | double support | (xed, xsd) (cm) | co-simulation | its margin (at s) | its sway: trunk "
                  "(deg), ZMP (mm) | fast path | its margin | construction on the plant's joints (at s) | fast path's "
                  "joints off (deg RMS) | plan's joints off (deg RMS) | the chain | its margin |",
                  "|" + "---|" * 13]
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for r in pool.map(_measured, cases):
                tc, dsf, xed, xsd = r["case"]
                lines.append(f"| {tc:g} | {dsf:g} | ({xed * 100:g}, {xsd * 100:g}) | {r['plant'].split(' at t = ')[0]} | "
                             f"{r['plant_margin'] * 1000:.3f} ({r['plant_time']:.3f}) | {r['sway'][0]:.2f}, "
                             f"{r['sway'][1] * 1000:.1f} | {r['fast']} | {r['fast_margin'] * 1000:.3f} | "
                             f"{r['rebuilt_margin'] * 1000:.3f} ({r['rebuilt_time']:.3f}) | {r['fast_rms']:.2f} | "
                             f"{r['plan_rms']:.2f} | {r['chain']} | {r['chain_margin'] * 1000:.3f} |")
                print(lines[-1], flush=True)
    write_page(args.page, lines)


if __name__ == "__main__":
    main()
