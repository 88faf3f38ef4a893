"""The paper's best pattern, (xed, xsd) = (2.5, 1.5) cm, at several cycle times: what the plan says
under each support rule and start, and what ideal tracking in the full co-simulation does with it.

Writes ``docs/results/paper_verdicts.md`` (its header names this command, the commit, the date and
the machine) and prints it.  Asserts nothing (a benchmark).

    python benchmarks/paper_verdicts.py [--tc 3 6 12 20] [--page docs/results/paper_verdicts.md]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from compare import provenance_line, write_page, git_commit as _git_commit

from cosim.pipeline import run_simulation
from cosim.model.setup import pattern_of, setup
from cosim.model.verdict import margin_holds
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
CONVENTIONS = [("touching", "rest"), ("feet", "rest"), ("touching", "mid_stride"), ("feet", "mid_stride")]


def planned(tc: float, rule: str, start: str) -> tuple[float, float]:
    s = setup(load(ROOT / "scenarios" / "paper.yaml", [f"gait.cycle_time={tc}", f"evaluation.support_polygon={rule}",
                                                       f"gait.start={start}"]))
    return pattern_of(s, 0.025, 0.015).min_margin()


def ideal(tc: float, rule: str, start: str) -> str:
    over = [f"gait.cycle_time={tc}", f"evaluation.support_polygon={rule}", f"gait.start={start}", "plant.mode=ideal",
            "plant.gif=false"]
    with tempfile.TemporaryDirectory(prefix="cosim-paper-") as tmp:
        sim = run_simulation(load(ROOT / "scenarios" / "paper.yaml", over), Path(tmp), 0.025, 0.015, frames=False)
    s = sim.summary["simulation"]
    if s["fallen"]:
        return f"falls at {s['end_time_s']:.2f} s, walked {s['walked_distance_m'] * 100:.1f} of " \
               f"{s['planned_distance_m'] * 100:.1f} cm"
    verdict = "stable" if s["stable"] else f"unstable ({s['verdict_reason']})"
    return f"walks {s['walked_distance_m'] * 100:.1f} of {s['planned_distance_m'] * 100:.1f} cm; {verdict}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tc", type=float, nargs="+", default=[3.0, 6.0, 12.0, 20.0])
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "results" / "paper_verdicts.md")
    args = ap.parse_args(argv)
    commit = _git_commit()  # the code that measures (taken before it runs)
    command = "python benchmarks/paper_verdicts.py" + (f" --tc {' '.join(f'{t:g}' for t in args.tc)}"
                                                       if args.tc != [3.0, 6.0, 12.0, 20.0] else "")
    lines = ["# The paper's best pattern under each convention", "",
             provenance_line(command, f"commit {commit}"), "",
             "The paper's robot (`scenarios/paper.yaml`), its best pattern (xed, xsd) = (2.5, 1.5) cm, rolling feet. "
             "Support rule: `touching` (the default: a foot supports where it touches the floor) or `feet` (the "
             "paper's heel-to-toe convention). Start: `rest` (the default: from a stand, to a stand) or "
             "`mid_stride` (the paper's). Planned: the minimum ZMP margin of the plan and its time; ideal: "
             "the same pattern tracked ideally by the PyBullet biped, judged by the walk's one verdict.", "",
             "| Tc (s) | rule | start | planned margin (mm) at t (s) | planned verdict | ideal tracking |",
             "|---|---|---|---|---|---|"]
    for tc in args.tc:
        for rule, start in CONVENTIONS:
            margin, when = planned(tc, rule, start)
            lines.append(f"| {tc:g} | {rule} | {start} | {margin * 1000:.2f} at {when:.3f} | "
                         f"{'stable' if margin_holds(margin) else 'UNSTABLE'} | {ideal(tc, rule, start)} |")
            print(lines[-1], flush=True)
    write_page(args.page, lines)


if __name__ == "__main__":
    main()
