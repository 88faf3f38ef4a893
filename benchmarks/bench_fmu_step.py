"""Benchmark: microseconds per Co-Simulation step of each actuator FMU, through FMPy's
low-level API as the master calls it (one SetReal of the inputs, one DoStep, one GetReal of the
outputs per step, 1 ms communication step).  Prints; asserts nothing.

    python benchmarks/bench_fmu_step.py
"""

import statistics
import time
from pathlib import Path

from cosim.fmi.fmu import open_fmu
from cosim.fmi.instance import FmuInstance

FMUS = Path(__file__).resolve().parents[1] / "fmus"
GOAL_US = 10.0
CASES = {
    "SMAJointActuator": (["theta_ref", "theta", "omega"], ["tau", "T_out", "xi_out"]),
    "SMAJointStandalone": (["theta_ref", "tau_load"], ["theta", "T_out", "xi_out"]),
    "FirstOrderLagJoint": (["theta_ref", "theta", "omega"], ["tau"]),
    "DCMotorJoint": (["theta_ref", "theta", "omega"], ["tau"]),
}


def per_step_us(path: Path, inputs, outputs, steps: int = 20000, repeats: int = 5) -> float:
    inst = FmuInstance(open_fmu(path), "bench", inputs, outputs)
    runs = []
    for _ in range(repeats):
        inst.reset()
        t0 = time.perf_counter()
        for k in range(steps):
            inst.input_values[0] = 0.1
            inst.step(1e-3)
            inst.outputs()
        runs.append((time.perf_counter() - t0) / steps * 1e6)
    inst.close()
    return statistics.median(runs)


def main() -> None:
    for folder, version in ((FMUS, "FMI 2.0"), (FMUS / "fmi3", "FMI 3.0")):
        for model, (inputs, outputs) in CASES.items():
            us = per_step_us(folder / f"{model}.fmu", inputs, outputs)
            print(f"{version} {model:20s} {us:6.2f} us per set+doStep+get; goal {GOAL_US:.0f} us -> ratio {us / GOAL_US:.2f}")


if __name__ == "__main__":
    main()
