"""The fast path's verdicts against the full co-simulation.

For each scenario (the paper's delay, lag and DC-motor actuators), every candidate of the grid
that reaches the real trajectory is judged both ways: `cosim run` (each joint's actuator alone,
the motion rebuilt from the real joints and the ground) and `cosim run --plant` (the PyBullet
biped with the actuator FMUs in lockstep).  Prints, per scenario, the candidates compared, the
verdicts that agree, the RMS and worst difference of the real margins (over the candidates
where both are finite), and writes both margins side by side to fast_vs_plant.csv.  Asserts
nothing (a benchmark).

    python benchmarks/fast_vs_plant.py [--resolution 0.005] [--set gait.cycle_time=12] [--out out/fast_vs_plant.csv]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.filter import Status, grid_values, sweep
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("paper_delay", "paper_lag", "paper_dc")
REACHED = (Status.STABLE, Status.UNSTABLE_REAL, Status.FALLEN)


def compare(name: str, resolution: float, overrides: list[str] = ()) -> pd.DataFrame:
    fast = load(ROOT / "scenarios" / f"{name}.yaml", [f"filter.resolution={resolution}", *overrides])
    grid = grid_values(fast["gait"]["step_length"], resolution)
    candidates = [(float(a), float(b)) for a in grid for b in grid]
    start = time.perf_counter()
    rows = [r for r in sweep(fast, candidates, progress=False) if r.status in REACHED]
    fast_s = time.perf_counter() - start
    plant = load(ROOT / "scenarios" / f"{name}.yaml", [f"filter.resolution={resolution}", *overrides,
                                                         "filter.real_trajectory=plant", "plant.gif=false"])
    start = time.perf_counter()
    judged = {(r.xed_m, r.xsd_m): r for r in sweep(plant, [(r.xed_m, r.xsd_m) for r in rows], progress=False)}
    plant_s = time.perf_counter() - start
    table = pd.DataFrame([{
        "scenario": name, "cycle_time_s": fast["gait"]["cycle_time"], "xed_m": r.xed_m, "xsd_m": r.xsd_m,
        "fast_status": r.status.value, "fast_margin_m": r.margin_real_m,
        "plant_status": judged[(r.xed_m, r.xsd_m)].status.value, "plant_margin_m": judged[(r.xed_m, r.xsd_m)].margin_real_m,
        "plant_reason": judged[(r.xed_m, r.xsd_m)].reason} for r in rows])
    table.attrs["seconds"] = (fast_s, plant_s)
    return table


def summary(table: pd.DataFrame) -> str:
    fast_ok = table["fast_status"] == "stable"
    plant_ok = table["plant_status"] == "stable"
    agree = int((fast_ok == plant_ok).sum())
    both = np.isfinite(table["fast_margin_m"]) & np.isfinite(table["plant_margin_m"])
    diff = (table["fast_margin_m"] - table["plant_margin_m"])[both]
    rms = float(np.sqrt(np.mean(diff ** 2))) if len(diff) else float("nan")
    worst = float(np.max(np.abs(diff))) if len(diff) else float("nan")
    fast_s, plant_s = table.attrs.get("seconds", (0, 0))
    if table.empty:
        return "no candidate reached the real trajectory"
    return (f"{table['scenario'].iloc[0]} at Tc = {table['cycle_time_s'].iloc[0]:g} s: {len(table)} candidates, verdicts agree on {agree} "
            f"({100 * agree / len(table):.0f} %): fast {int(fast_ok.sum())} stable, plant {int(plant_ok.sum())} stable "
            f"({int((table['plant_status'] == 'fallen').sum())} fell); margins where both finite ({int(both.sum())}): "
            f"RMS difference {rms * 1000:.1f} mm, worst {worst * 1000:.1f} mm; wall {fast_s:.1f} s fast, {plant_s:.1f} s plant")


def main() -> None:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--resolution", type=float, default=0.005)
    args.add_argument("--out", type=Path, default=ROOT / "out" / "fast_vs_plant.csv")
    args.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    args.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                      help="a scenario override for both runs, e.g. --set gait.cycle_time=12")
    a = args.parse_args()
    os.chdir(ROOT)
    tables = []
    for name in a.scenarios:
        table = compare(name, a.resolution, a.overrides)
        print(summary(table), flush=True)
        tables.append(table)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    pd.concat(tables).to_csv(a.out, index=False, float_format="%.6g")
    print(f"both margins per candidate: {a.out}")


if __name__ == "__main__":
    main()
