"""Can the paper's robot stand on its sized SMA joints, and walk from a settled stand?

The robot, its wires warmed in the fixture as every lockstep run starts, is released in its start
pose and stands on its own for ``--stand`` seconds (the reference held there), the drives'
feedback settling it; then the paper's best pattern begins.  For each pair of drive gains
(K_p, K_i of SMADrive) it prints whether the robot stood, the largest joint error and the trunk
pitch at the end of the stand, and how long the walk lasted.  The lockstep is the scenario's
(PyBullet at 0.25 ms, the FMUs exchanging every 1 ms, implicit coupling).

Asserts nothing (a benchmark).

    python benchmarks/standing.py [--stand 10] [--gains 0,0 0.5,0.2 1,0.5] [--set gait.cycle_time=3 ...]
    python benchmarks/standing.py --scenario scenarios/sma_walker.yaml --gains none   (the worm-gear joint)
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from cosim.master.runs import simulate_pattern, sized_actuators
from cosim.model.body import JOINTS
from cosim.model.setup import requested_pattern
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stand", type=float, default=10.0, help="seconds of standing before the walk (default 10)")
    parser.add_argument("--gains", nargs="+", default=["0,0", "0.3,0.1", "0.5,0.2", "0.7,0.3", "1,0.5"],
                        help="K_p,K_i pairs (default: 0,0 0.3,0.1 0.5,0.2 0.7,0.3 1,0.5)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml",
                        help="the scenario (default scenarios/paper.yaml); --gains none keeps its actuators' own "
                             "parameters (for a joint without K_p, K_i: scenarios/sma_walker.yaml)")
    args = parser.parse_args()
    s, pattern, _, _ = requested_pattern(load(args.scenario, args.set))
    sized = sized_actuators(s, pattern)
    specs, table, parameters = sized.specs, sized.torques, sized.parameters
    h = s.scenario["plant"]["time_step"]
    print(f"{s.scenario['name']}: the robot on its sized joints: {args.stand:g} s standing, then the pattern "
          f"(Tc = {s.gait.cycle_time:g} s)")
    print("K_p   K_i    stood     |error| at the end, rad   trunk pitch, rad   the walk")
    for pair in args.gains:
        if pair == "none":
            kp = ki = "-"
            gains = parameters
        else:
            kp, ki = (float(x) for x in pair.split(","))
            gains = {j: dict(v, K_p=kp, K_i=ki) for j, v in parameters.items()}
            kp, ki = f"{kp:g}", f"{ki:g}"
        with tempfile.TemporaryDirectory() as tmp:
            run = simulate_pattern(s, pattern, specs, time_step=h, output_every=40, work=Path(tmp), parameters=gains,
                                   torques=table, stand=args.stand)
        result, trace = run.result, run.table
        if result.time < args.stand:
            print(f"{kp:<5} {ki:<5}  fell at {result.time:.2f} s ({result.reason})")
            continue
        k = int(np.argmin(np.abs(trace["time"] - (args.stand - 0.05))))
        error = max(abs(trace[j][k] - trace[f"{j}_ref"][k]) for j in JOINTS)
        walked = "walked the pattern" if result.completed else f"fell {result.time - args.stand:.2f} s in ({result.reason})"
        print(f"{kp:<5} {ki:<5}  yes       {error:<25.3f} {trace['trunk_pitch'][k]:<+18.3f} {walked}")


if __name__ == "__main__":
    main()
