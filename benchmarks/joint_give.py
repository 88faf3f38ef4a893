"""How far a lagging joint gives under its load, in the fast path and in the full co-simulation.

The paper's lag and delay actuators exist twice in modelica/: the joint FMU the plant runs
(``FirstOrderLagJoint``, ``TransportDelayJoint``: the lagged or delayed angle held by a position
loop of stiffness K_p, which gives under the joint's torque) and a standalone model that is exactly
the lagged or delayed reference whatever the load (the paper's idealisation).  For one candidate
of the agreement matrix this runs the full co-simulation once and the fast path three ways:

* ``standalone``: each joint through the standalone model (what the fast path ran before);
* ``joint FMU``: each joint's own FMU coupled to Eq 12's one-joint load (the fast path now);
* ``plant joints``: the fast path's construction (``model/real_motion.py``) from the co-simulation's
  own joint angles, which tells the construction's share of a disagreement from the joints'.

It writes, per joint, the RMS difference of the fast path's joint angle from the co-simulation's
over the walk, and of the standalone's once the co-simulation's joint torque over K_p is taken off
(what the loop gives), and each run's verdict; the page ``docs/results/joint_give.md`` (its header
names this command, the commit, the date and the machine).  Asserts nothing (a benchmark).

    python benchmarks/joint_give.py [--model lag] [--tc 12] [--ds 0.06] [--dsf 0.2] [--feet flat]
                                    [--xed 0.015] [--xsd 0.015] [--page docs/results/joint_give.md]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np
from agreement import MODELS, gait_overrides
from compare import git_commit, provenance_line, write_page

ROOT = Path(__file__).resolve().parents[1]
SIBLING = {"lag": "fmus/FirstOrderLagStandalone.fmu", "delay": "fmus/TransportDelayStandalone.fmu"}


def fast_run(scenario, xed: float, xsd: float):
    """The fast path's real joints, motion and verdict of one candidate (None, reason where a stage
    before the real motion ends it)."""
    from cosim.filter import absolute_fmus
    from cosim.filter import candidate as c
    from cosim.model.verdict import margin_holds, margin_reason

    ctx = c.context_for(absolute_fmus(scenario.data), scenario.source)
    result = c.CandidateResult(xed_m=xed, xsd_m=xsd)
    pattern = c.pattern_stage(ctx.setup, result)
    table = c.torque_stage(ctx.setup, pattern, result)
    _, parameters = c.sizing_stage(ctx, table, result)
    detail = c.CandidateDetail(pattern=pattern, torques=table, sizing={})
    try:
        c.real_stage(ctx, pattern, table, parameters, detail, result)
        holds = margin_holds(result.margin_real_m)
        verdict = "stable" if holds else "unstable: " + margin_reason(c.REAL_ZMP, result.margin_real_m)
    except c._Stop as stop:  # noqa: SLF001 (the stage's own verdict, as evaluate_candidate reads it)
        verdict = f"unstable: {stop.reason}"
    return ctx, pattern, table, parameters, detail, result, verdict


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="lag", choices=list(SIBLING))
    ap.add_argument("--tc", type=float, default=12.0)
    ap.add_argument("--ds", type=float, default=0.06)
    ap.add_argument("--dsf", type=float, default=0.2)
    ap.add_argument("--feet", default="flat")
    ap.add_argument("--xed", type=float, default=0.015)
    ap.add_argument("--xsd", type=float, default=0.015)
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "results" / "joint_give.md")
    args = ap.parse_args(argv)

    from cosim.model.body import JOINTS
    from cosim.model.real_motion import real_motion_from_joints
    from cosim.model.verdict import WINDOW, margin_holds, running_median, windowed_margin
    from cosim.pipeline import cosimulate
    from cosim.scenario import load

    yaml = ROOT / "scenarios" / f"{MODELS[args.model]}.yaml"
    # the fast path one joint at a time (filter.real_trajectory: standalone), with each of the two models
    over = gait_overrides(args.tc, args.ds, args.dsf, args.feet, 2) + ["filter.real_trajectory=standalone"]
    standalone = [f"actuators.{j}.standalone_fmu={ROOT / SIBLING[args.model]}" for j in JOINTS]
    runs = {"standalone": fast_run(load(yaml, over + standalone), args.xed, args.xsd),
            "joint FMU": fast_run(load(yaml, over), args.xed, args.xsd)}
    ctx, pattern, table, parameters, _, _, _ = runs["joint FMU"]
    s = ctx.setup
    with tempfile.TemporaryDirectory(prefix="cosim-give-") as tmp:
        sim = cosimulate(s, pattern, ctx.specs, Path(tmp), parameters, table)
    trace = {k: np.asarray(v) for k, v in sim.run.table.items()}
    t = pattern.time
    walked = t >= s.run_up
    plant = {j: np.interp(t, trace["time"], trace[j]) for j in JOINTS}
    # the torque the loop holds, its touchdown spikes (a few ms, which the joint's inertia takes and
    # the loop does not) left out: the running median over the walk's one window (model.verdict)
    torque = {j: running_median(t, np.interp(t, trace["time"], trace[f"tau_{j}"])) for j in JOINTS}
    stiffness = {j: float(ctx.specs[j].parameters["K_p"]) for j in JOINTS}

    def rms_deg(x):
        return math.degrees(float(np.sqrt(np.mean(x[walked] ** 2))))

    rows = []
    for j in JOINTS:
        alone, coupled = runs["standalone"][4].real_joints[j], runs["joint FMU"][4].real_joints[j]
        # the loop holds theta = theta_lag - tau / K_p (FirstOrderLagJoint's tau = K_p (theta_lag - theta) - K_d omega)
        rows.append((j, rms_deg(alone - plant[j]), rms_deg(alone - torque[j] / stiffness[j] - plant[j]),
                     rms_deg(coupled - plant[j])))
    e = s.scenario["evaluation"]
    rebuilt = real_motion_from_joints(s.body, t, plant, float(pattern.columns["hip_x"][0]), s.gait.double_support_time,
                                      e["support_polygon"]).columns
    rebuilt_margin = windowed_margin(t, rebuilt["zmp_x"], rebuilt["support_min_x"], rebuilt["support_max_x"], s.run_up,
                                     rebuilt["evaluated"])[0]

    verdicts = [("full co-simulation", "stable" if sim.verdict.stable else f"unstable: {sim.verdict.reason}",
                 sim.verdict.margin_m)]
    for name, run in runs.items():
        verdicts.append((f"fast path, {name}", run[6], run[5].margin_real_m))
    verdicts.append(("fast path's construction from the co-simulation's joint angles",
                     "stable" if margin_holds(rebuilt_margin) else "unstable (windowed margin)", rebuilt_margin))

    command = "python benchmarks/joint_give.py" + "".join(
        f" --{k} {v:g}" if isinstance(v, float) else f" --{k} {v}" for k, v in
        (("model", args.model), ("tc", args.tc), ("ds", args.ds), ("dsf", args.dsf), ("feet", args.feet),
         ("xed", args.xed), ("xsd", args.xsd)))
    lines = ["# How far a lagging joint gives under its load", "", provenance_line(command, f"commit {git_commit()}"), "",
             f"One candidate of [the agreement matrix](agreement.md): `{MODELS[args.model]}`, Tc {args.tc:g} s, "
             f"Ds {args.ds:g} m, double support {args.dsf:g}, {args.feet} feet, (xed, xsd) = ({args.xed:g}, {args.xsd:g}) m; "
             f"K_p = {stiffness[JOINTS[0]]:g} N·m/rad on every joint. RMS over the walk (from the run-up on), degrees.", "",
             "| joint | standalone − co-simulation | standalone − τ/K_p − co-simulation | joint FMU − co-simulation |",
             "|---|---|---|---|"]
    lines += [f"| {j} | {a:.3f} | {b:.3f} | {c:.3f} |" for j, a, b, c in rows]
    lines += ["", f"τ is the co-simulation's joint torque (its running median over {WINDOW * 1000:g} ms: a touchdown's "
              "spike of a few milliseconds is taken by the joint's inertia, not the loop): the standalone model is the "
              "loop's reference, the co-simulation's joint that reference less what the loop gives. The joint FMU runs "
              "under the load of ideal tracking (Eq 12's τ_g, the plan's), not the lagging walk's own.", "",
              "| run | verdict | windowed margin (mm) |", "|---|---|---|"]
    lines += [f"| {name} | {v} | {m * 1000:.3f} |" for name, v, m in verdicts]
    write_page(args.page, lines)


if __name__ == "__main__":
    main()
