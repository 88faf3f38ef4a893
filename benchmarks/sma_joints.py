"""The two SMA joint designs on the SMA biped in the full co-simulation: the paper's bias-spring
pulley (``SMAJointActuator``) and the antagonistic pair on a self-locking worm (``SMAWormJoint``),
on the gait of ``scenarios/sma_walker.yaml``.

Each case is ``cosim simulate scenarios/sma_walker.yaml`` with the case's overrides (the worm at
several rated stresses ``actuation.max_stress``, series-spring stiffnesses ``K_t`` and exchange
steps; the bias-spring joint with the paper's actuation settings).  For each it prints and writes
whether the robot stands (10 s, released in its start pose), whether it walked the pattern, how
far, the walk's verdict, the electrical energy per step (one Tc) and the peak current of its
joints, the mechanical work they did, and the wires' hottest temperature and highest stress; and
the fast path's verdict on the same pattern with its own account of the electrical energy.

Writes ``docs/results/sma_joints.md`` (its header names this command, the commit, the date and the
machine) and the README's block that sets the two joints side by side.  The rows are journaled
in ``--out``/rows.jsonl as they finish: a second run computes only what is missing (a row of
other code is measured again; ``--page-only`` writes the page and the block from the journal's
rows as they are, naming their commits).  Asserts nothing (a benchmark).

    python benchmarks/sma_joints.py [--workers 2] [--out out/sma_joints] [--page docs/results/sma_joints.md]
                                    [--page-only]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from compare import machine, provenance_line, replace_block, git_commit as _git_commit

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "sma_walker.yaml"
JOINTS = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")


def _every(key: str, value) -> list[str]:
    return [f"actuators.{j}.{key}={value}" for j in JOINTS]


def _ankles(key: str, value) -> list[str]:
    return [f"actuators.{j}.{key}={value}" for j in ("ankle_r", "ankle_l")]


# the paper's joint (the bias-spring pulley) at the paper's actuation settings, on the walker's gait
BIAS_SPRING = (_every("fmu", "fmus/SMAJointActuator.fmu") + _every("parameters", "{}")
               + ["actuation.pulley_radius=0.005", "actuation.max_voltage=18", "actuation.overdrive=3",
                  "actuation.max_stress=172e6", "actuation.max_wires=100", "plant.communication_step=0.001"])

# (case, what it is, overrides of sma_walker.yaml)
CASES = [
    ("worm 60 MPa", "the shipped scenario: ankles' series springs 15 N.m/rad", []),
    ("worm 60 MPa, pattern (1, 1) cm", "the shipped design on (xed, xsd) = (1, 1) cm", ["control.xed=0.01"]),
    ("worm 60 MPa, ankles 10", "ankles' springs 10 N.m/rad", _ankles("parameters.K_t", 10)),
    ("worm 60 MPa, ankles 30", "every spring 30 N.m/rad, the FMU's default", _ankles("parameters.K_t", 30)),
    ("worm 60 MPa, c_t 0.1", "every spring damped at 0.1, twice the default", _every("parameters.c_t", 0.1)),
    ("worm 60 MPa, c_t 0.15", "every spring damped at 0.15", _every("parameters.c_t", 0.15)),
    ("worm 60 MPa, K_t 100", "every spring 100 N.m/rad", _every("parameters.K_t", 100)),
    ("worm 86 MPa", "rated stress 86 MPa", ["actuation.max_stress=86e6"]),
    ("worm 172 MPa", "rated stress 172 MPa (Flexinol's)", ["actuation.max_stress=172e6"]),
    ("worm 60 MPa, 1 ms", "the FMUs exchanging every 1 ms", ["plant.communication_step=0.001"]),
    ("bias spring", "the paper's joint, the paper's actuation settings (5 mm pulley, 18 V, 172 MPa)", BIAS_SPRING),
]


def measure(case: str, overrides: list[str]) -> dict:
    from cosim.pipeline import run_simulation
    from cosim.scenario import load

    with tempfile.TemporaryDirectory(prefix="cosim-sma-") as tmp:
        sim = run_simulation(load(SCENARIO, overrides + ["plant.gif=false"]), Path(tmp), frames=False)
    s, t = sim.summary["simulation"], sim.run.table
    energy = s.get("energy", {})

    def column_max(suffixes) -> float | None:
        values = [float(np.max(t[c])) for c in t if any(c.endswith(x) for x in suffixes) and len(t[c])]
        return max(values) if values else None

    return {"case": case, **stands(overrides), "fallen": s["fallen"], "end_time_s": s["end_time_s"],
            "walked_m": s["walked_distance_m"], "planned_m": s["planned_distance_m"], "stable": s["stable"],
            "reason": s["verdict_reason"],
            "electrical_J_per_step": sum(e["electrical_J_per_step"] or 0.0 for e in energy.values()),
            "peak_current_A": max((e["peak_current_A"] or 0.0 for e in energy.values()), default=None),
            "mechanical_J_per_step": sum(e["mechanical_J_per_step"] or 0.0 for e in energy.values()),
            "max_temperature_K": column_max((".T_a", ".T_b", ".T_out")),
            "max_stress_Pa": column_max((".sigma_a", ".sigma_b", ".sigma_out")),
            "wires": bundles(s["actuators"]),
            **fast(overrides),
            "commit": _git_commit()}


def fast(overrides: list[str]) -> dict:
    """The same pattern judged by the fast path (the actuators alone, then the rebuilt chain): its
    status and its account of the wires' electrical energy per step, beside the co-simulation's."""
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.scenario import load

    scenario = load(SCENARIO, overrides + ["plant.gif=false", "filter.real_trajectory=standalone"])
    c = scenario["control"]
    result = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, c["xed"], c["xsd"])
    energy = [v for v in result.energy_J_per_step.values() if np.isfinite(v)]
    return {"fast_status": result.status.value, "fast_reason": result.reason,
            "fast_electrical_J_per_step": float(sum(energy)) if energy else None}


def bundles(actuators: dict) -> dict[str, str]:
    """Each joint's sized bundle as the page gives it, from the summary's ``actuators`` rows."""
    return {j: f"{a['wires']} x {a['diameter'] * 1e6:.0f} um, {a['length']:.2f} m"
            + (f", N {a['ratio']:g}" if "ratio" in a else "") for j, a in actuators.items()}


STAND = 10.0  # s the robot stands, the reference held in its start pose (benchmarks/standing.py's test)


def stands(overrides: list[str]) -> dict:
    """Whether the robot, released in its start pose on its sized joints, stands STAND seconds."""
    import dataclasses

    from cosim.master.runs import simulate_pattern, sized_actuators
    from cosim.model.setup import requested_pattern
    from cosim.scenario import load

    s, pattern, _, _ = requested_pattern(load(SCENARIO, overrides + ["plant.gif=false"]))
    sized = sized_actuators(s, pattern)  # sized for the walk, as in the walk
    start = dataclasses.replace(pattern, time=pattern.time[:2], columns={k: v[:2] for k, v in pattern.columns.items()},
                                contact={k: v[:2] for k, v in pattern.contact.items()})
    with tempfile.TemporaryDirectory(prefix="cosim-stand-") as tmp:
        run = simulate_pattern(s, start, sized.specs, time_step=s.scenario["plant"]["time_step"], output_every=40,
                               work=Path(tmp), parameters=sized.parameters, torques=sized.torques, stand=STAND)
    return {"stands": bool(run.result.completed and run.result.time >= STAND),
            "stand_end_s": float(run.result.time), "stand_reason": run.result.explain()}


def page(rows: list[dict], commit: str) -> str:
    lines = ["# The two SMA joints on the SMA biped", "",
             provenance_line("python benchmarks/sma_joints.py", f"commit {commit}"), "",
             "The gait of `scenarios/sma_walker.yaml` (the paper's 0.40 m, 1 kg robot; Tc 12 s, Ds 6 cm, flat feet, "
             "from rest to rest), in the full co-simulation (PyBullet at 0.25 ms, the actuator FMUs in lockstep). "
             "Energy: the drives' electrical energy into every wire, per step (one Tc, averaged over the run), the "
             "largest current one joint draws, and the positive mechanical work of all six joints per step. "
             "Limits: the wires' hottest temperature and highest stress over the run. The fast path (`cosim run` "
             "without `--plant`: each actuator's standalone sibling alone, then the rebuilt chain) judges the same "
             "pattern; its electrical energy per step is its own account from the siblings' power.", "",
             f"Stands: released in its start pose, the reference held there, it stands {STAND:g} s.", "",
             "| case | stands? | walks? | walked / planned | verdict | electrical per step | peak current | "
             "mechanical per step | hottest wire | highest stress | fast path | fast path's electrical per step |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    by_case = {r["case"]: r for r in rows}
    for case, what, _ in CASES:
        r = by_case.get(case)
        if r is None:
            continue
        walks = f"falls at {r['end_time_s']:.1f} s" if r["fallen"] else "walks the pattern"
        verdict = "stable" if r["stable"] else f"unstable: {r['reason']}"
        fmt = (lambda v, f: f.format(v) if v is not None else "n/a")
        stood = f"{STAND:g} s" if r["stands"] else f"falls at {r['stand_end_s']:.2f} s"
        lines.append(f"| {case} ({what}) | {stood} | {walks} | {r['walked_m'] * 100:.1f} / {r['planned_m'] * 100:.1f} cm | "
                     f"{verdict} | {fmt(r['electrical_J_per_step'] / 1e3, '{:.1f} kJ')} | "
                     f"{fmt(r['peak_current_A'], '{:.1f} A')} | {fmt(r['mechanical_J_per_step'], '{:.2f} J')} | "
                     f"{fmt(r['max_temperature_K'], '{:.1f} K')} | "
                     f"{fmt(r['max_stress_Pa'] / 1e6 if r['max_stress_Pa'] is not None else None, '{:.0f} MPa')} | "
                     f"{r['fast_status'].replace('_', ' ')} | "
                     f"{fmt(r['fast_electrical_J_per_step'] / 1e3 if r['fast_electrical_J_per_step'] is not None else None, '{:.1f} kJ')} |")
    lines += ["", "The sized bundles (per joint: wires x diameter, length, and the worm's ratio):", ""]
    for case, _, _ in CASES:
        r = by_case.get(case)
        if r is not None:
            lines.append(f"- {case}: " + "; ".join(f"{j} {w}" for j, w in r["wires"].items()))
    return "\n".join(lines) + "\n"


BEGIN, END = "<!-- sma joints: written by benchmarks/sma_joints.py -->", "<!-- end of the sma joints -->"
SIDE_BY_SIDE = {"worm 60 MPa": "stiff: antagonistic wires on a self-locking worm (`scenarios/sma_walker.yaml`)",
                "bias spring": "the paper's: a wire against a bias spring, the paper's actuation settings"}


def readme_block(rows: list[dict], commits: str) -> str:
    """The two joint designs side by side, the shipped walker's case and the paper's joint."""
    by_case = {r["case"]: r for r in rows}
    lines = [BEGIN, "", "| SMA joint | stands 10 s? | walks the pattern? | verdict | electrical per step | peak current "
             "| mechanical per step |", "|---|---|---|---|---|---|---|"]
    for case, what in SIDE_BY_SIDE.items():
        r = by_case.get(case)
        if r is None:
            continue
        stood = "yes" if r["stands"] else f"no, falls at {r['stand_end_s']:.2f} s"
        walks = f"no, falls at {r['end_time_s']:.1f} s" if r["fallen"] else "yes"
        lines.append(f"| {what} | {stood} | {walks} | {'stable' if r['stable'] else 'unstable'} | "
                     f"{r['electrical_J_per_step'] / 1e3:.1f} kJ | {r['peak_current_A']:.1f} A | "
                     f"{r['mechanical_J_per_step']:.2f} J |")
    lines += ["", f"Written by `python benchmarks/sma_joints.py` at commit {commits}, {machine()}; every case, the "
              "sized bundles and the fast path's account: [docs/results/sma_joints.md](docs/results/sma_joints.md).",
              "", END]
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "sma_joints")
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "results" / "sma_joints.md")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md", help="the README whose block is rewritten")
    ap.add_argument("--page-only", action="store_true", help="write the page and the block from the journal")
    args = ap.parse_args(argv)
    commit = _git_commit()
    args.out.mkdir(parents=True, exist_ok=True)
    journal = args.out / "rows.jsonl"
    rows = [json.loads(x) for x in journal.read_text().splitlines()] if journal.is_file() else []
    if args.page_only:
        rows = list({r["case"]: r for r in rows}.values())  # the newest row of each case
        todo = []
    else:
        rows = [r for r in rows if r["commit"] == commit]  # a result of other code is measured again
        done = {r["case"] for r in rows}
        todo = [(c, o) for c, _, o in CASES if c not in done]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(measure, c, o): c for c, o in todo}
        for f in as_completed(futures):
            row = f.result()
            rows.append(row)
            with journal.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(f"{row['case']}: {'fell at %.1f s' % row['end_time_s'] if row['fallen'] else 'walked'}", flush=True)
    commits = ", ".join(sorted({r["commit"] for r in rows})) or commit
    text = page(rows, commits)
    args.page.parent.mkdir(parents=True, exist_ok=True)
    args.page.write_text(text)
    readme = replace_block(args.readme.read_text(), BEGIN, END, readme_block(rows, commits))
    if readme is not None:
        args.readme.write_text(readme)
    print(text)


if __name__ == "__main__":
    main()
