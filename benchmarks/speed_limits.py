"""The speed limit of each actuator model at one gait: ``cosim speed-limit`` (the filter's
bisection over the cycle time, each cycle time judged by the filter's fast path over the (xed,
xsd) grid) on the SMA walker (``scenarios/sma_walker.yaml``, the stiff SMA joint), on the same
robot and gait with the paper's bias-spring SMA joint (``benchmarks/sma_joints.py``'s settings),
and on the paper's delay and its lag (``scenarios/paper_delay.yaml`` and
``scenarios/paper_lag.yaml`` with the walker's gait set on them); and, the fast path being a
screen, the full co-simulation (``cosim simulate``) of each limit's best candidate at the limit.

Writes ``docs/results/speed_limits.md`` (its header names this command, the commit, the date and
the machine) and the README's block between its two markers.  Asserts nothing (a benchmark).

    python benchmarks/speed_limits.py [--workers 2] [--out out/speed_limits] [--page-only] [--only paper_delay paper_lag]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from compare import provenance_line, replace_block, git_commit, machine
from sma_joints import BIAS_SPRING

ROOT = Path(__file__).resolve().parents[1]
WALKER = "sma_walker"
# the walker's gait, set on the other scenarios so that the three share one gait and one robot
GAIT = ["gait.cycle_time=12.0", "gait.step_length=0.06", "gait.double_support_fraction=0.2", "gait.feet=flat",
        "gait.cycles=2.5", "filter.resolution=0.01"]
SEARCH = ["filter.speed_limit.min_cycle_time=3.0", "filter.speed_limit.tolerance=0.5"]
# case -> (scenario, its overrides)
CASES = {"sma_walker": ("sma_walker", []), "bias spring": ("sma_walker", BIAS_SPRING),
         "paper_delay": ("paper_delay", GAIT), "paper_lag": ("paper_lag", GAIT)}
BEGIN, END = "<!-- speed limits: written by benchmarks/speed_limits.py -->", "<!-- end of the speed limits -->"


def command(name: str) -> list[str]:
    scenario, overrides = CASES[name]
    sets = [a for s in overrides + SEARCH for a in ("--set", s)]
    return ["cosim", "speed-limit", f"scenarios/{scenario}.yaml", *sets]


def run(name: str, out: Path, workers: int) -> dict:
    folder = out / name.replace(" ", "_")
    if folder.exists():  # a search again replaces this benchmark's own earlier one (cosim refuses a used --out)
        shutil.rmtree(folder)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "cosim", *command(name)[1:], "--out", str(folder),
                           "--workers", str(workers)], cwd=ROOT, capture_output=True, text=True)
    row = {"name": name, "exit": done.returncode, "seconds": time.perf_counter() - start,
           "message": (done.stderr.strip().splitlines() or [""])[-1]}
    summary = folder / "summary.json"
    if done.returncode in (0, 3) and summary.is_file():
        s = json.loads(summary.read_text())
        limit = s.get("speed_limit") or {}
        row.update(cycle_time_s=limit.get("cycle_time_s"), unstable_below_s=limit.get("unstable_below_s"),
                   tolerance_s=limit.get("tolerance_s"), tried=len(limit.get("bisection", [])))
        best = s.get("best")
        if best:
            row.update(xed_m=best.get("xed_m"), xsd_m=best.get("xsd_m"), margin_real_m=best.get("margin_real_m"))
    folder.mkdir(parents=True, exist_ok=True)  # a search that stops at once may not have made it
    if row.get("cycle_time_s") is not None and row.get("xed_m") is not None:
        row.update(confirm(name, row, folder / "confirmed"))
    (folder / "row.json").write_text(json.dumps(row))
    return row


def confirm_command(name: str, row: dict) -> list[str]:
    """``cosim simulate`` of the limit's best candidate: the scenario at the limit's cycle time."""
    scenario, overrides = CASES[name]
    at = [f"gait.cycle_time={row['cycle_time_s']:g}", f"control.xed={row['xed_m']:g}", f"control.xsd={row['xsd_m']:g}"]
    kept = [o for o in overrides if not o.startswith("gait.cycle_time=")]  # the limit's, not the search's start
    return ["cosim", "simulate", f"scenarios/{scenario}.yaml", *[a for s in kept + at for a in ("--set", s)]]


def confirm(name: str, row: dict, folder: Path) -> dict:
    """The full co-simulation's verdict on the limit's best candidate (the fast path is a screen)."""
    if folder.exists():
        shutil.rmtree(folder)
    done = subprocess.run([sys.executable, "-m", *confirm_command(name, row), "--out", str(folder)], cwd=ROOT,
                          capture_output=True, text=True)
    summary = folder / "summary.json"
    if not summary.is_file():
        return {"confirmed": (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1]}
    sim = json.loads(summary.read_text())["simulation"]
    verdict = "stable" if sim["stable"] else sim["verdict_reason"]
    margin = "" if sim.get("margin_m") is None else f", windowed margin {sim['margin_m'] * 1000:.2f} mm"
    return {"confirmed": verdict + margin}


def table(rows: list[dict]) -> list[str]:
    out = ["| actuators | speed limit (Tc, s) | unstable below (s) | best (xed, xsd) at the limit (cm) | "
           "real margin there (mm) | cycle times tried | the full co-simulation there | the command |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cmd = "`" + " ".join(command(r["name"])) + "`"
        if r.get("cycle_time_s") is None:
            out.append(f"| {r['name']} | none | | | | | | {cmd}: {r['message']} |")
            continue
        below = "none tried" if r.get("unstable_below_s") is None else f"{r['unstable_below_s']:g}"
        best = "" if r.get("xed_m") is None else f"({r['xed_m'] * 100:g}, {r['xsd_m'] * 100:g})"
        margin = "" if r.get("margin_real_m") is None else f"{r['margin_real_m'] * 1000:.2f}"
        confirmed = r.get("confirmed", "")
        if confirmed:
            confirmed = f"{confirmed} (`{' '.join(confirm_command(r['name'], r))}`)"
        out.append(f"| {r['name']} | {r['cycle_time_s']:g} | {below} | {best} | {margin} | {r.get('tried', '')} | "
                   f"{confirmed} | {cmd} |")
    return out


def judge_of(name: str) -> str:
    """The fast path's judge of a case's real motion (``filter.real_trajectory: auto`` resolved)."""
    from cosim.filter import absolute_fmus
    from cosim.filter.candidate import JUDGES, context_for
    from cosim.scenario import load

    scenario, overrides = CASES[name]
    sc = load(ROOT / "scenarios" / f"{scenario}.yaml", overrides)
    return JUDGES[context_for(absolute_fmus(sc.data), sc.source).real_trajectory]


def page(rows: list[dict], commit: str) -> str:
    judges = {}
    for r in rows:
        judges.setdefault(judge_of(r["name"]), []).append(r["name"])
    lines = ["# The speed limit of each actuator model at one gait", "",
             provenance_line("python benchmarks/speed_limits.py", ("commits " if "," in commit else "commit ") + commit), "",
             "`cosim speed-limit` bisects the cycle time between 3 s and the scenario's 12 s to within 0.5 s, "
             "each cycle time judged by the filter's fast path over the 4 x 4 (xed, xsd) grid ([the "
             "filter](../filter.md)). The four share the SMA walker's robot and gait (flat feet, 6 cm steps, "
             "20 % double support, 2.5 steps from rest): the SMA walker's own stiff SMA joint "
             "(`scenarios/sma_walker.yaml`), the paper's bias-spring SMA joint at the paper's actuation settings "
             "(as on [the two SMA joints' page](sma_joints.md)), and the paper's delay and lag models with that "
             "gait set on them. The fast path's judge of the real motion is its default (`filter.real_trajectory: "
             "auto`): " + "; ".join(f"the {j} for {', '.join(names)}" for j, names in judges.items()) + ". "
             "The fast path is a screen: a speed limit it finds is worth what its verdicts are, and [the judges "
             "against each other](agreement.md) gives, per model, the walks it passes that the full co-simulation "
             "rejects; the full co-simulation's verdict on each limit's best candidate is its own column "
             "(`cosim simulate` at the limit). `--set filter.real_trajectory=plant` makes the "
             "full co-simulation the judge of the whole search, at many times the cost. \"none tried\": the shortest cycle time "
             "searched (3 s) is already stable.", ""]
    return "\n".join(lines + table(rows)) + "\n"


def readme_block(rows: list[dict], commit: str) -> str:
    return "\n".join([BEGIN, "", *table(rows), "",
                      f"Written by `python benchmarks/speed_limits.py` at {'commits' if ',' in commit else 'commit'} {commit}, {machine()}; the date and "
                      "the search: [docs/results/speed_limits.md](docs/results/speed_limits.md).", "", END])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "speed_limits")
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "results" / "speed_limits.md")
    ap.add_argument("--page-only", action="store_true", help="write the page and the README block from --out")
    ap.add_argument("--only", nargs="*", default=list(CASES), choices=list(CASES),
                    help="search these again; the others' rows are read from --out (each row names its commit)")
    args = ap.parse_args(argv)
    commit = git_commit()
    rows = []
    for name in CASES:
        saved = args.out / name.replace(" ", "_") / "row.json"
        if args.page_only or name not in args.only:
            row = json.loads(saved.read_text())
        else:
            row = run(name, args.out, args.workers)
            row["commit"] = commit
            saved.write_text(json.dumps(row))
        print(row, flush=True)
        rows.append(row)
    commits = ", ".join(sorted({r.get("commit", commit) for r in rows}))
    text = page(rows, commits)
    args.page.write_text(text)
    readme = ROOT / "README.md"
    written = replace_block(readme.read_text(), BEGIN, END, readme_block(rows, commits))
    if written is not None:
        readme.write_text(written)
    print(text)


if __name__ == "__main__":
    main()
