"""The plant mode's speed-ups change no result: the batched FMU exchange (C, against
the Python path) and PyBullet's 20 solver iterations for actuator-driven runs (against the 100 of
ideal tracking).  Without them is COSIM_NO_BATCH=1 and runs.DRIVE_SOLVER_ITERATIONS = 100."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cosim.master.runs as runs
from cosim.filter import grid_values, sweep
from cosim.model.body import JOINTS
from cosim.scenario import load
from helpers import DC_WALK, PAPERS, dc_walk

ROOT = Path(__file__).resolve().parents[1]
DC = ROOT / "scenarios" / "paper_dc.yaml"


def without_speedups(monkeypatch):
    monkeypatch.setenv("COSIM_NO_BATCH", "1")
    monkeypatch.setattr(runs, "DRIVE_SOLVER_ITERATIONS", 100)


def test_the_dc_walk_is_the_same_with_and_without_the_speedups(tmp_path, monkeypatch):
    fast, pattern = dc_walk(tmp_path)
    without_speedups(monkeypatch)
    slow, _ = dc_walk(tmp_path)
    assert fast.result.status == slow.result.status == "ok"
    worst = {j: np.max(np.abs(fast.table[j] - slow.table[j])) / np.ptp(pattern.columns[j]) for j in JOINTS}
    print("largest difference, % of each joint's range:", {j: round(100 * v, 3) for j, v in worst.items()})
    assert max(worst.values()) < 0.02  # the coupling issue's tolerance; measured 0.02-0.07 %
    assert max(worst.values()) > 0  # the iterations did change the run (the test compares two things)


def test_the_plant_mode_surface_is_the_same_with_and_without_the_speedups(monkeypatch):
    # the paper's gait on a 5 x 5 grid (of the 4 candidates that pass the planned-ZMP check, 2 fall
    # in ideal tracking and 2 on their DC motors: measured) and helpers.DC_WALK's candidate, which
    # walks (a real margin of 6 mm)
    sweeps = [(load(DC, ["filter.real_trajectory=plant", "filter.resolution=0.015", *PAPERS]), None),
              (load(DC, ["filter.real_trajectory=plant", *DC_WALK]), [(0.015, 0.0)])]

    def surface():
        out = {}
        for scenario, candidates in sweeps:
            if candidates is None:
                grid = grid_values(scenario["gait"]["step_length"], 0.015)
                candidates = [(float(a), float(b)) for a in grid for b in grid]
            out.update({(scenario["gait"]["feet"], r.key): r
                        for r in sweep(scenario, candidates, executor="serial", progress=False)})
        return out

    fast = surface()
    without_speedups(monkeypatch)
    slow = surface()
    assert {k: r.status for k, r in fast.items()} == {k: r.status for k, r in slow.items()}
    walked = [k for k, r in slow.items() if np.isfinite(r.margin_real_m)]
    fell = [k for k, r in slow.items() if r.status.value == "fallen"]
    assert walked and fell  # candidates reached the plant, and both kinds of end are compared
    for k in walked:
        assert fast[k].margin_real_m == pytest.approx(slow[k].margin_real_m, abs=1e-4), k
    for k in fell:  # "... at t = 5.053 s": the same fall, within 10 ms (measured 3 ms)
        at = [float(r.reason.rsplit("t = ", 1)[1].split()[0]) for r in (fast[k], slow[k])]
        assert at[0] == pytest.approx(at[1], abs=0.01), (fast[k].reason, slow[k].reason)
