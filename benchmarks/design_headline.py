"""The fastest walk each actuator model makes: ``cosim design`` on the four shipped actuator
scenarios within a stated budget, beside the filter's own (xed, xsd) grid at the scenario's gait.

For each of ``scenarios/paper_delay.yaml``, ``paper_lag.yaml``, ``paper_dc.yaml`` and
``sma_walker.yaml``:

* ``cosim design SCENARIO --out OUT/<name> --timeout <budget> --workers W --quiet`` (the
  scenario's default search space, its sampler and screen), and from its ``pareto.csv`` the
  fastest walk the full co-simulation confirmed: speed, Tc, step, double support, feet, (xed,
  xsd), windowed margin, energy per metre, and the ``cosim simulate`` command that reproduces it;
* ``cosim run SCENARIO --plant`` (the filter's (xed, xsd) grid at the scenario's own gait, judged
  by the full co-simulation): its verdict and best pattern.

Writes the results page ``docs/results/design.md`` (its header names this command, the commit, the
date and the machine); the README's headline table is that page's table.  A second run with the
same --out reuses the finished studies and grids (``--page-only`` only rewrites the page).
Asserts nothing (a benchmark).

    python benchmarks/design_headline.py [--minutes 12] [--workers 2] [--out out/design]
                                         [--page docs/results/design.md] [--page-only]
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
from compare import git_commit, machine, replace_block  # the benchmarks' one description of the code and machine

from cosim.model.verdict import MIN_MARGIN

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ["paper_delay", "paper_lag", "paper_dc", "sma_walker"]
PAGE = ROOT / "docs" / "results" / "design.md"


def run(cmd: list[str], log: Path) -> tuple[int, float]:
    start = time.perf_counter()
    with log.open("w") as f:
        rc = subprocess.run(cmd, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT).returncode
    return rc, time.perf_counter() - start


def measure(name: str, out: Path, minutes: float, workers: int) -> dict:
    """Run (or reuse) the study and the grid of one scenario; their wall times and exit codes."""
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    record = folder / "headline.json"
    done = json.loads(record.read_text()) if record.exists() else {}
    scenario = f"scenarios/{name}.yaml"
    if "design" not in done:
        study = folder / "study"
        if study.exists():
            raise SystemExit(f"{study} holds an unfinished study: remove it to measure again")
        rc, wall = run([sys.executable, "-m", "cosim", "design", scenario, "--out", str(study), "--trials", "100000",
                        "--timeout", str(minutes * 60), "--workers", str(workers), "--quiet"], folder / "design.log")
        done["design"] = {"exit": rc, "wall_s": wall, "minutes": minutes, "workers": workers, "commit": git_commit()}
        record.write_text(json.dumps(done, indent=1))
    if "grid" not in done:
        grid = folder / "grid"
        rc, wall = run([sys.executable, "-m", "cosim", "run", scenario, "--plant", "--out", str(grid), "--quiet",
                        "--workers", str(workers)], folder / "grid.log")
        done["grid"] = {"exit": rc, "wall_s": wall, "commit": git_commit()}
        record.write_text(json.dumps(done, indent=1))
    return done


def fastest(name: str, folder: Path) -> dict:
    """The study's fastest confirmed walk, and the command that reproduces it from the repository."""
    from cosim.filter.design import search_space, overrides_of
    from cosim.scenario import load

    scenario = load(ROOT / "scenarios" / f"{name}.yaml")
    trials = pd.read_csv(folder / "study" / "trials.csv")
    walks = trials[trials.stage == "feasible"]  # the fastest of them is on the Pareto front
    stages = trials.stage.value_counts()
    # the plan's false stable: planned stable, yet ideal tracking (the torque run) fell
    fell = trials.reason.fillna("").str.startswith("tracking_failed") & (trials.planned_margin_m >= MIN_MARGIN)
    row = {"trials": len(trials), "stages": ", ".join(f"{n} {s}" for s, n in stages.items()),
           "planned_stable": int((trials.planned_margin_m >= MIN_MARGIN).sum()), "fell_ideal": int(fell.sum()),
           "fell_rolling": int((fell & (trials.get("gait.feet") == "rolling")).sum()),
           "fell_max_planned_mm": float(trials.planned_margin_m[fell].max() * 1000) if fell.any() else float("nan")}
    if walks.empty:
        return row
    best = walks.sort_values("speed_m_s", ascending=False).iloc[0]
    dims = search_space(scenario)
    values = {d.key: best[d.key] for d in dims}
    over = overrides_of(dims, values)
    gait = load(ROOT / "scenarios" / f"{name}.yaml", over)
    row.update(best=best, gait=gait["gait"], xed=gait.xed, xsd=gait.xsd,
               command=f"cosim simulate scenarios/{name}.yaml " + " ".join(f"--set {o}" for o in over))
    return row


BANDS = (3.0, 4.0, 6.0, 10.0, 20.0)  # s: the cycle-time bands the falls are counted in


def falls(name: str, folder: Path) -> list[str]:
    """The study's falls (ideal tracking or the co-simulation) by cycle-time band: how many, the
    median seconds they stood (what grades them for the sampler) and the median share of their
    pattern (the grading before, docs/design.md); the pattern's length is the trial's own plan."""
    from cosim.filter.design import overrides_of, search_space
    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    trials = pd.read_csv(folder / "study" / "trials.csv")
    if "lasted_s" not in trials:
        return []
    fell = trials[trials.stage.isin(["plant", "ideal"]) & trials.lasted_s.notna()].copy()
    if fell.empty:
        return []
    dims = search_space(load(ROOT / "scenarios" / f"{name}.yaml"))
    shares = []
    for _, trial in fell.iterrows():
        s = load(ROOT / "scenarios" / f"{name}.yaml", overrides_of(dims, {d.key: trial[d.key] for d in dims}))
        shares.append(trial.lasted_s / float(pattern_of(setup(s), s.xed, s.xsd).time[-1]))
    fell["share"] = shares
    labels = [f"Tc {lo:g}-{hi:g} s" for lo, hi in zip(BANDS, BANDS[1:])]
    fell["band"] = pd.cut(fell["gait.cycle_time"], BANDS, labels=labels, include_lowest=True)
    out = []
    for band, group in fell.groupby("band", observed=True):
        out.append(f"{band}: {len(group)}, stood {group.lasted_s.median():.1f} s, "
                   f"{group.share.median() * 100:.0f} % of the pattern")
    return out


def grid_result(folder: Path) -> str:
    summary = json.loads((folder / "grid" / "summary.json").read_text())
    g = summary["scenario"]["gait"]
    at = f"Tc {g['cycle_time']:g} s, Ds {g['step_length'] * 100:g} cm"
    best = summary.get("best")
    if not best:
        return f"{at}: {summary['verdict']} (no stable pattern of {summary['candidates']})"
    return (f"{at}: best (xed, xsd) = ({best['xed_m'] * 100:.2g}, {best['xsd_m'] * 100:.2g}) cm, margin "
            f"{best['margin_real_m'] * 1000:.2f} mm ({summary['counts'].get('stable', 0)} stable of "
            f"{summary['candidates']})")


README = ROOT / "README.md"
START, END = "<!-- design headline: written by benchmarks/design_headline.py -->", "<!-- end of the design headline -->"


def header(commit: str) -> str:
    return (f"Generated by `python benchmarks/design_headline.py` at commit {commit} on "
            f"{datetime.date.today().isoformat()}, {machine()}.")


def table(out: Path, records: dict) -> tuple[list[str], list[str]]:
    """The headline table's lines and the commands that reproduce each row's walk."""
    lines = ["| actuators | budget | trials (stage reached) | fastest walk | Tc (s) | step (cm) | double support | "
             "feet | (xed, xsd) (cm) | margin (mm) | energy (J/m) | the filter's grid at the scenario's gait |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    commands = []
    for name, rec in records.items():
        folder = out / name
        f = fastest(name, folder)
        d = rec["design"]
        budget = f"{d['minutes']:g} min, {d['workers']} workers"
        grid = grid_result(folder)
        if "best" not in f:
            lines.append(f"| {name} | {budget} | {f['trials']} ({f['stages']}) | none walks | | | | | | | | {grid} |")
            continue
        b, g = f["best"], f["gait"]
        e = b.get("energy_J_per_m", float("nan"))  # (an objective only where the actuators report power)
        energy = "" if pd.isna(e) else f"{e:.3g}"
        lines.append(f"| {name} | {budget} | {f['trials']} ({f['stages']}) | {b['speed_m_s'] * 100:.2f} cm/s | "
                     f"{g['cycle_time']:.3g} | {g['step_length'] * 100:.3g} | {g['double_support_fraction']:.2f} | "
                     f"{g['feet']} | ({f['xed'] * 100:.2g}, {f['xsd'] * 100:.2g}) | {b['margin_m'] * 1000:.2f} | "
                     f"{energy} | {grid} |")
        commands.append(f"- {name}: `{f['command']}`")
    return lines, commands


def readme(text: str, rows: list[str], commit: str) -> str:
    """The README with its headline block (between the markers) rewritten."""
    # (the README carries no dates: the page's header has this run's)
    block = [START, "", *rows, "", f"Written by `python benchmarks/design_headline.py` at commit {commit}, {machine()}; "
             "the date and the commands that reproduce each walk: [docs/results/design.md](docs/results/design.md).",
             "", END]
    written = replace_block(text, START, END, "\n".join(block))
    if written is None:
        raise SystemExit(f"the README has no design headline markers ({START} ... {END})")
    return written


def page(out: Path, records: dict, commit: str) -> str:
    lines = ["# The fastest walk of each actuator model", "",
             f"{header(commit)} Do not edit by hand: run the command again.", "",
             "Each row is `cosim design` on the scenario (its default search space: Tc 3-20 s, step 4-12 cm, "
             "double support 0.15-0.4, rolling or flat feet, xed and xsd up to Ds/2; the plan screens, the full "
             "co-simulation judges) within the stated wall-clock budget, and its fastest walk on the Pareto front. "
             "The margin is the walk's windowed ZMP margin (the one verdict, `docs/judges.md`); energy is the "
             "wires' electrical energy per metre walked (none for the delay, lag and DC models). The last column "
             "is `cosim run SCENARIO --plant`: the filter's (xed, xsd) grid at the scenario's own gait, judged by "
             "the full co-simulation.", "",
             ]
    rows, commands = table(out, records)
    lines += rows
    lines += ["", "The plan's false stable in each study: trials whose plan was stable (margin at least the verdict's MIN_MARGIN) and whose "
              "ideal tracking fell (the torque run of the filter's candidate, `tracking_failed`):", ""]
    for name in records:
        f = fastest(name, out / name)
        extra = (f", {f['fell_rolling']} of them on rolling feet, planned margins up to {f['fell_max_planned_mm']:.2f} mm"
                 if f["fell_ideal"] else "")
        lines.append(f"- {name}: {f['fell_ideal']} of {f['planned_stable']} planned-stable trials{extra}")
    lines += ["", "Each study's falls (in ideal tracking or the co-simulation) by cycle time: how many, the median "
              "seconds they stood (what grades a fall for the sampler, `docs/design.md`) and the median share of "
              "their own pattern:", ""]
    for name in records:
        bands = falls(name, out / name)
        lines.append(f"- {name}: " + ("; ".join(bands) if bands else "none"))
    lines += ["", "The commands that reproduce each fastest walk (`cosim simulate` prints its verdict):", "",
              *commands, "", "Each study's trials, front and figure are in `" + str(out.relative_to(ROOT) if out.is_relative_to(ROOT) else out)
              + "/<scenario>/study` (`optuna-dashboard <that>/study.db` shows it).", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=12.0, help="each study's wall-clock budget")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "design")
    ap.add_argument("--page", type=Path, default=PAGE)
    ap.add_argument("--readme", type=Path, default=README, help="the README whose headline block is rewritten")
    ap.add_argument("--page-only", action="store_true", help="rewrite the page from the finished runs")
    ap.add_argument("--only", nargs="*", default=SCENARIOS, choices=SCENARIOS)
    args = ap.parse_args()
    out = args.out.resolve()
    commit = git_commit()
    records = {}
    for name in SCENARIOS:
        record = out / name / "headline.json"
        if args.page_only or name not in args.only:
            if record.exists():
                records[name] = json.loads(record.read_text())
            continue
        print(f"{name}: design ({args.minutes:g} min) and the grid ...", flush=True)
        records[name] = measure(name, out, args.minutes, args.workers)
        print(f"   {records[name]}", flush=True)
    commits = {r[k]["commit"] for r in records.values() for k in ("design", "grid")}
    commit = ", ".join(sorted(commits)) if commits else commit
    args.page.write_text(page(out, records, commit))
    args.readme.write_text(readme(args.readme.read_text(), table(out, records)[0], commit))
    print(f"wrote {args.page} and the headline table in {args.readme}")


if __name__ == "__main__":
    main()
