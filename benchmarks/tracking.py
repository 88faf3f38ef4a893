"""How well each joint of the paper's best pattern follows its reference through its actuator
(the tracking benchmark).  Prints, per joint, the RMS and peak tracking error and the
effective delay (the lag that maximises the cross-correlation of the real angle with the
reference) for three actuators of the same sized wire, each alone against the joint's load as
the filter's fast path runs it:

* SMAJointStandalone: the SMA wire with its drive (stress-shifted hysteresis, minor loops,
  latent heat; the drive's preview of the pattern), sized as the filter sizes it;
* FirstOrderLagStandalone: the paper's simplification, a lag of Eq 17's time constant;
* TransportDelayStandalone: the paper's own actuator model, a pure delay of Eq 17's time.

Asserts nothing (a benchmark).

    python benchmarks/tracking.py [--set gait.cycle_time=3] [--set control.xed=0.025 ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cosim.actuation.load import eq12_inertia, eq12_load_torque
from cosim.actuation.real import joint_trajectory
from cosim.actuation.sizing import sustained_torque
from cosim.filter.candidate import CandidateResult, context_for, pattern_stage, sizing_stage, torque_stage
from cosim.master.runs import WARMUP
from cosim.model.body import JOINTS
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
ACTUATORS = {"SMA": "paper", "Eq 17 lag": "paper_lag", "delay": "paper_delay"}


def effective_delay(time: np.ndarray, reference: np.ndarray, real: np.ndarray) -> float:
    """The shift (>= 0) of the reference that best matches the real angle (cross-correlation)."""
    dt = float(time[1] - time[0])
    a, b = reference - reference.mean(), real - real.mean()
    lags = np.arange(0, len(a) // 2)
    score = [np.dot(a[:len(a) - k], b[k:]) / (len(a) - k) for k in lags]
    return float(lags[int(np.argmax(score))] * dt)


def real_joints(name: str, overrides: list[str]) -> tuple[np.ndarray, dict, dict]:
    scenario = load(ROOT / "scenarios" / f"{name}.yaml", overrides)
    ctx = context_for(scenario.data, scenario.source)
    result = CandidateResult(xed_m=scenario["control"]["xed"], xsd_m=scenario["control"]["xsd"])
    pattern = pattern_stage(ctx.setup, result)
    table = torque_stage(ctx.setup, pattern, result)
    _, parameters = sizing_stage(ctx, table, result)
    inertia = eq12_inertia(ctx.setup.body)
    f = scenario["filter"]
    dt = float(pattern.time[1] - pattern.time[0])
    real, refs = {}, {}
    for j in JOINTS:
        sustained = np.interp(pattern.time, table["time"],
                              sustained_torque(table[f"tau_{j}"], f["torque_time_step"], settle=0.0))
        load_torque = eq12_load_torque(sustained, inertia[j], pattern.columns[j], dt)
        real[j] = joint_trajectory(ctx.specs[j], parameters.get(j, {}), inertia[j], pattern.time, pattern.columns[j],
                                   load_torque, f["standalone_step"], WARMUP, planned=sustained)
        refs[j] = pattern.columns[j]
    return pattern.time, refs, real


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    rows = {}
    for label, name in ACTUATORS.items():
        try:
            time, refs, real = real_joints(name, args.set)
        except Exception as exc:  # noqa: BLE001  a stage's verdict (no torques if ideal tracking falls, ...)
            status = getattr(getattr(exc, "status", None), "value", type(exc).__name__)
            raise SystemExit(f"tracking.py: the default candidate stops before its actuators ({status}): {exc}") from None
        for j in JOINTS:
            err = real[j] - refs[j]
            rows.setdefault(j, {})[label] = (float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err))),
                                             effective_delay(time, refs[j], real[j]))
    print(f"tracking of the paper's best pattern ({' '.join(args.set) or 'scenario defaults'}), angles in mrad, delays in s")
    print(f"{'joint':8s}" + "".join(f"{label:>27s}" for label in ACTUATORS))
    print(f"{'':8s}" + "".join(f"{'rms':>9s}{'peak':>9s}{'delay':>9s}" for _ in ACTUATORS))
    for j in JOINTS:
        print(f"{j:8s}" + "".join(f"{rows[j][a][0] * 1e3:9.1f}{rows[j][a][1] * 1e3:9.1f}{rows[j][a][2]:9.3f}"
                                  for a in ACTUATORS))
    sma = np.array([rows[j]["SMA"][0] for j in JOINTS])
    lag = np.array([rows[j]["Eq 17 lag"][0] for j in JOINTS])
    print(f"SMA RMS / lag RMS per joint: {' '.join(f'{r:.2f}' for r in sma / lag)} "
          f"(goal: at most 1 at every joint: {'met' if np.all(sma <= lag) else 'not met'})")


if __name__ == "__main__":
    main()
