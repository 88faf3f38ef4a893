"""How stiff each sized SMA joint of the paper's best pattern is against a deflection, beside the
stiffness the implicit coupling linearises with (issues 11 and 12).

Each joint-interface FMU (SMAJointActuator, sized as the filter sizes it) is warmed in the start
pose as the plant's fixture warms it; then the master turns the joint by ``--delta`` rad over
10 ms and holds it 10 ms more, at the pattern's start reference.  Printed per joint: the FMU's
instantaneous ∂τ/∂θ (its directional derivative: the wire elastic at fixed temperature and
martensite fraction, with the bias spring), the torque change per radian measured 20 ms after the
deflection began, their ratio, and what the martensite fraction and the temperature did.  The
deflection itself moves ξ (Eq 15's stress shifts the transformation, and the minor-loop model
resumes a branch at once after a reversal), so the joint gives way by more than its elastic
stiffness says, faster than the drive's thermal loop can answer.

Asserts nothing (a benchmark).

    python benchmarks/sma_stiffness.py [--delta 0.01] [--set gait.cycle_time=3 ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cosim.master.drives import FmuDrive
from cosim.master.reference import Reference
from cosim.master.runs import sized_actuators
from cosim.master.wiring import build_actuators
from cosim.model.body import JOINTS
from cosim.model.setup import requested_pattern
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
H = 1e-3  # s, the master's step here


def measure(reference: Reference, specs, parameters, delta: float) -> list[dict[str, float]]:
    drive = FmuDrive(reference, build_actuators(specs, parameters, max_step=H), coupling="implicit")
    try:
        drive.reset(H)
        drive.hold(3000)
        q0, rest = reference.q[0].copy(), np.zeros(len(JOINTS))
        drive.exchange(q0, q0, rest, H)
        tau0, elastic = drive.torque.copy(), drive.linear.stiffness.copy()
        before = [dict(zip(a.record_names, a.instance.outputs().copy())) for a in drive.actuators]
        ramp = 10
        for k in range(ramp):
            drive.exchange(q0, q0 + delta * (k + 1) / ramp, np.full(len(JOINTS), delta / (ramp * H)), H)
        for _ in range(10):
            drive.exchange(q0, q0 + delta, rest, H)
        after = [dict(zip(a.record_names, a.instance.outputs().copy())) for a in drive.actuators]
        measured = (drive.torque - tau0) / delta
    finally:
        drive.close()
    rows = []
    for j, joint in enumerate(JOINTS):
        def value(outputs, suffix):
            return next(v for k, v in outputs[j].items() if k.endswith(suffix))
        rows.append({"joint": joint, "elastic": -elastic[j], "measured": -measured[j],
                     "xi": (value(before, "xi_out"), value(after, "xi_out")),
                     "T": (value(before, "T_out"), value(after, "T_out")),
                     "sigma": value(before, "sigma_out")})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--delta", type=float, default=0.01, help="deflection, rad (default 0.01)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    s, pattern, _, _ = requested_pattern(load(ROOT / "scenarios" / "paper.yaml", args.set))
    sized = sized_actuators(s, pattern)
    specs, table, parameters = sized.specs, sized.torques, sized.parameters
    reference = Reference.from_pattern(pattern, H, table)
    for delta in (args.delta, -args.delta):
        print(f"deflection {delta:+.3f} rad in 10 ms, held 10 ms (positive: the wire shortens)")
        print("joint     stiffness, N.m/rad: elastic  after 20 ms  ratio     xi before -> after     T, C       sigma, MPa")
        for r in measure(reference, specs, parameters, delta):
            print(f"{r['joint']:<8} {r['elastic']:>27.2f} {r['measured']:>12.2f} {r['measured'] / r['elastic']:>7.2f}"
                  f"   {r['xi'][0]:.3f} -> {r['xi'][1]:.3f}   {r['T'][0] - 273.15:5.1f} -> {r['T'][1] - 273.15:5.1f}"
                  f"   {r['sigma'] / 1e6:6.0f}")


if __name__ == "__main__":
    main()
