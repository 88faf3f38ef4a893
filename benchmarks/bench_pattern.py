"""Benchmark: pattern + ZMP for one (xed, xsd) candidate of the paper scenario (2.5 steps at
1 kHz).  Prints timings; asserts nothing (shared machines are noisy).

    python benchmarks/bench_pattern.py
"""

import statistics
import time
from pathlib import Path

from cosim.scenario import load
from cosim.model.setup import pattern_of, setup

GOAL_MS = 20.0


def main(repeats: int = 50) -> None:
    s = setup(load(Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"))
    pattern_of(s, 0.025, 0.015)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        pattern_of(s, 0.025, 0.015)
        times.append((time.perf_counter() - t0) * 1e3)
    median = statistics.median(times)
    print("pattern + ZMP over 2.5 steps at 1 kHz (7501 samples): "
          f"median {median:.2f} ms, min {min(times):.2f} ms over {repeats} runs; "
          f"goal {GOAL_MS:.0f} ms -> ratio {median / GOAL_MS:.2f}")


if __name__ == "__main__":
    main()
