"""Benchmark: the full paper grid (13 x 13) of `cosim run` in the default real-trajectory mode,
with 1 and with 2 local workers.  Prints the wall times, the parallel efficiency, the time per
candidate and the CPU split between pattern, torques (ideal tracking), sizing and the actuator
FMUs; then what the FMU isolation costs: the watched workers (the default, `--executor
process`) against a plain process pool (`pool`) with 2 workers, and against this process alone
(`serial`) with 1.  Asserts nothing (the machine is shared and noisy).

    python benchmarks/bench_filter.py
"""

import os
import time
from pathlib import Path

from cosim.filter import grid_values, sweep
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 10.0


def main() -> None:
    os.chdir(ROOT)
    scenario = load(ROOT / "scenarios" / "paper.yaml")
    grid = grid_values(scenario["gait"]["step_length"], scenario["filter"]["resolution"])
    candidates = [(float(a), float(b)) for a in grid for b in grid]
    walls = {}
    for workers in (1, 2):
        start = time.perf_counter()
        rows = sweep(scenario, candidates, workers=workers, progress=False)
        walls[workers] = time.perf_counter() - start
        split = {k: sum(r.timing.get(k, 0.0) for r in rows) for k in
                 ("pattern_s", "torques_s", "sizing_s", "actuators_s")}
        went_on = sum(1 for r in rows if r.timing.get("torques_s", 0) > 0)
        print(f"{workers} worker(s): {len(rows)} candidates in {walls[workers]:.2f} s "
              f"({walls[workers] / len(rows) * 1000:.0f} ms per candidate; {went_on} went past the pattern check); "
              "CPU split: " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in split.items()))
    print(f"goal {GOAL_S:.0f} s with 2 workers -> ratio {walls[2] / GOAL_S:.2f}; "
          f"parallel efficiency 1 -> 2 workers: {walls[1] / (2 * walls[2]) * 100:.0f} % (goal >= 85 %)")
    for executor, workers in (("pool", 2), ("serial", 1)):
        start = time.perf_counter()
        sweep(scenario, candidates, executor=executor, workers=workers, progress=False)
        plain = time.perf_counter() - start
        print(f"isolation with {workers} worker(s): watched {walls[workers]:.2f} s against {executor} {plain:.2f} s "
              f"-> cost {(walls[workers] / plain - 1) * 100:+.0f} % (goal at most +10 %)")


if __name__ == "__main__":
    main()
