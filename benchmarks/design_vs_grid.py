"""How many full co-simulations ``cosim design`` needs against the filter's (xed, xsd) grid.

At one fixed gait, the grid (``cosim run SCENARIO --plant``) co-simulates every (xed, xsd) of the
grid whose plan is stable, and keeps the best windowed margin.  The search (``cosim design`` over
``control.xed`` and ``control.xsd`` alone, on [0, Ds/2], with the plan as its screen, one worker)
runs in chunks of trials, each chunk a ``--resume`` of the study, until a walk's margin is within
1 mm of the grid's best or it has co-simulated as many candidates as the grid did.  Its count is
the number of trials that reached the full co-simulation up to and including that walk.  Several
seeds, as a search is random, for each sampler: multivariate TPE as ``cosim design`` makes it
(random for twice the space's keys, here 4 trials), TPE after Optuna's default 10
(``design.startup_trials=10``), and NSGA-II on the first three seeds (it rarely reaches the
grid's best within the grid's count, and each search then runs to that count); goal: at most a
third of the grid's count.

Prints the counts and writes ``docs/results/design_vs_grid.md`` (the command, the commit, the date
and the machine in its header).  Asserts nothing (a benchmark).

    python benchmarks/design_vs_grid.py [--scenario paper_dc] [--tc 6] [--ds 0.06] [--dsf 0.2] [--feet flat]
                                        [--resolution 0.005] [--seeds 1 2 3 4 5] [--samplers tpe tpe:10 nsga2] [--chunk 3]
                                        [--out out/design_vs_grid]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
from compare import provenance_line, git_commit  # the benchmarks' one description of the code and machine

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "results" / "design_vs_grid.md"
WITHIN = 0.001  # m: "the grid's best margin within 1 mm"
SCREENED = {"unreachable", "unstable_pattern"}  # the grid's candidates that never reach the co-simulation


def cosim(args: list[str], log: Path) -> int:
    with log.open("a") as f:
        return subprocess.run([sys.executable, "-m", "cosim", *args], cwd=ROOT, stdout=f,
                              stderr=subprocess.STDOUT).returncode


def grid(scenario: str, over: list[str], out: Path) -> dict:
    folder = out / "grid"
    if not (folder / "surface.csv").exists():
        shutil.rmtree(folder, ignore_errors=True)
        start = time.perf_counter()
        cosim(["run", scenario, "--plant", "--out", str(folder), "--quiet", "--workers", "2",
               *[x for o in over for x in ("--set", o)]], out / "grid.log")
        (out / "grid_wall_s").write_text(f"{time.perf_counter() - start:.1f}")
    surface = pd.read_csv(folder / "surface.csv")
    judged = surface[~surface.status.isin(SCREENED)]
    stable = surface[surface.status == "stable"]
    return {"points": len(surface), "cosimulated": len(judged), "stable": len(stable),
            "best_m": float(stable.margin_real_m.max()) if len(stable) else float("nan"),
            "best_at": (tuple(stable.loc[stable.margin_real_m.idxmax(), ["xed_m", "xsd_m"]]) if len(stable) else None),
            "wall_s": float((out / "grid_wall_s").read_text()) if (out / "grid_wall_s").exists() else float("nan")}


def search(scenario: str, over: list[str], half: float, sampler: str, seed: int, target: float, cap: int, chunk: int,
           out: Path) -> dict:
    """Chunks of trials until a walk reaches the target margin or the co-simulations reach the cap."""
    label = sampler.replace(":", "_startup")
    folder = out / f"search_{label}_seed{seed}"
    shutil.rmtree(folder, ignore_errors=True)
    space = {"control.xed": {"low": 0.0, "high": half}, "control.xsd": {"low": 0.0, "high": half}}
    name, _, startup = sampler.partition(":")  # "tpe:4": TPE after 4 random trials (design.startup_trials)
    sets = over + [f"design.space={json.dumps(space)}", f"design.seed={seed}", "design.screen=plan",
                   f"design.sampler={name}"] + ([f"design.startup_trials={int(startup)}"] if startup else [])
    start = time.perf_counter()
    trials = pd.DataFrame()
    resume: list[str] = []
    while True:
        cosim(["design", scenario, "--out", str(folder), "--trials", str(chunk), "--workers", "1", "--quiet",
               *resume, *[x for o in sets for x in ("--set", o)]], out / f"search_{label}_seed{seed}.log")
        resume = ["--resume"]
        trials = pd.read_csv(folder / "trials.csv").sort_values("number")
        judged = trials[trials.stage.isin(["plant", "feasible"])].reset_index(drop=True)
        hit = judged.index[(judged.stage == "feasible") & (judged.margin_m >= target)]
        if len(hit):
            return {"sampler": sampler, "seed": seed, "reached": True, "cosimulations": int(hit[0]) + 1, "trials": len(trials),
                    "margin_m": float(judged.margin_m[hit[0]]), "wall_s": time.perf_counter() - start}
        if len(judged) >= cap or len(trials) >= 6 * cap:
            best = judged[judged.stage == "feasible"].margin_m.max() if len(judged) else float("nan")
            return {"sampler": sampler, "seed": seed, "reached": False, "cosimulations": len(judged), "trials": len(trials),
                    "margin_m": float(best), "wall_s": time.perf_counter() - start}


def page(args, g: dict, runs: list[dict], commit: str) -> str:
    third = g["cosimulated"] / 3
    lines = ["# The design search against the (xed, xsd) grid", "",
             provenance_line("python benchmarks/design_vs_grid.py", f"commit {commit}"), "",
             f"`scenarios/{args.scenario}.yaml` at a fixed gait: Tc {args.tc:g} s, step {args.ds * 100:g} cm, double "
             f"support {args.dsf:g}, {args.feet} feet, {args.cycles:g} steps. The grid is the filter's (xed, xsd) grid "
             f"at {args.resolution * 100:g} cm (`cosim run --plant`); the search is `cosim design` over xed and xsd "
             f"in [0, Ds/2] with the plan as its screen, one worker, in chunks of {args.chunk} trials. A search's count "
             "is the full co-simulations it ran up to its first walk within 1 mm of the grid's best margin. Goal: at "
             "most a third of the grid's count. Samplers: `tpe` is multivariate TPE as `cosim design` makes it, random "
             "for its first twice-the-keys trials (4 here), `tpe:N` the same after N random trials (`--set "
             "design.startup_trials=N`; 10 is Optuna's default), `nsga2` NSGA-II (on the first three seeds).", "",
             f"- grid: {g['points']} points, {g['cosimulated']} co-simulated (the others planned unstable or "
             f"unreachable), {g['stable']} stable; best margin {g['best_m'] * 1000:.2f} mm at (xed, xsd) = "
             f"({g['best_at'][0] * 100:.2g}, {g['best_at'][1] * 100:.2g}) cm; {g['wall_s']:.0f} s with 2 workers",
             "", "| sampler | seed | reached | co-simulations | against the grid's | trials (with the screened) | "
             "margin (mm) | wall (s) |", "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['sampler']} | {r['seed']} | {'yes' if r['reached'] else 'no'} | {r['cosimulations']} | "
                     f"{r['cosimulations'] / g['cosimulated']:.2f} | {r['trials']} | {r['margin_m'] * 1000:.2f} | "
                     f"{r['wall_s']:.0f} |")
    lines.append("")
    for sampler in dict.fromkeys(r["sampler"] for r in runs):
        counts = sorted(r["cosimulations"] if r["reached"] else float("inf") for r in runs if r["sampler"] == sampler)
        median = counts[len(counts) // 2]
        verdict = (f"the median search needs {median:g} co-simulations, {median / g['cosimulated']:.2f} of the grid's "
                   f"{g['cosimulated']} (goal at most {third:.1f}: {'met' if median <= third else 'not met'})"
                   if median != float("inf") else "the median search did not reach the grid's best within the grid's "
                   "count")
        lines.append(f"- {sampler}: {verdict}.")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper_dc")
    ap.add_argument("--tc", type=float, default=6.0)
    ap.add_argument("--ds", type=float, default=0.06)
    ap.add_argument("--dsf", type=float, default=0.2)
    ap.add_argument("--feet", default="flat")
    ap.add_argument("--cycles", type=float, default=2.0)
    ap.add_argument("--resolution", type=float, default=0.005)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--samplers", nargs="+", default=["tpe", "tpe:10", "nsga2"],
                    help="tpe, nsga2, or tpe:N (TPE after N random trials, design.startup_trials)")
    ap.add_argument("--chunk", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "design_vs_grid")
    ap.add_argument("--page", type=Path, default=PAGE)
    args = ap.parse_args()
    commit = git_commit()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    scenario = f"scenarios/{args.scenario}.yaml"
    over = [f"gait.cycle_time={args.tc}", f"gait.step_length={args.ds}", f"gait.double_support_fraction={args.dsf}",
            f"gait.feet={args.feet}", f"gait.cycles={args.cycles}", f"filter.resolution={args.resolution}",
            "plant.gif=false"]
    g = grid(scenario, over, out)
    print(f"grid: {g}", flush=True)
    target = g["best_m"] - WITHIN
    with ThreadPoolExecutor(2) as pool:  # two searches at once, one worker each (the machine's 2 cores)
        runs = list(pool.map(lambda job: search(scenario, over, args.ds / 2, *job, target, g["cosimulated"],
                                                args.chunk, out),
                             [(sampler, seed) for sampler in args.samplers
                              for seed in (args.seeds[:3] if sampler == "nsga2" else args.seeds)]))
    for r in runs:
        print(f"search: {r}", flush=True)
    args.page.write_text(page(args, g, runs, commit))
    print(f"wrote {args.page}")


if __name__ == "__main__":
    main()
