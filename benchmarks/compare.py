"""Every speed figure the project tracks, measured in one run; prints, asserts nothing.

1. Our master against ``fmpy.simulate_fmu`` and libcosimpy stepping the same FMU at 1 ms, at
   1 000, 10 000 and 100 000 steps, with the ratios.
2. The lockstep overhead: the co-simulation's wall time over PyBullet alone (replaying the
   torques) plus the FMUs alone (replaying their inputs), with the explicit coupling (the DC
   robot) and the implicit one (the SMA robot).
3. The filter's grid on the paper's robot: the fast path (``scenarios/paper.yaml``) and the
   plant mode (``scenarios/paper_dc.yaml --plant``), each with 1 and 2 workers, and the parallel
   efficiency.
4. The Dask executor against the process pool, both with 2 workers, on a loopback LocalCluster
   (the fast path's full grid; the best of two interleaved runs of each).
5. How the fast path's time grows with the grid (7 x 7, 13 x 13, 25 x 25) and with the pattern
   length (2.5, 5 and 10 steps: the stages of ``scenarios/flat.yaml``'s candidate).
6. ``cosim design``'s trials: one full-co-simulation trial (every stage, in this process) against
   PyBullet stepping the same walk alone, replaying its torques; the share of trials the screen
   settles without the plant (the default space); and a study's parallel efficiency from 1 to 2
   workers (the same trials count and seed, over (xed, xsd) at a gait whose trials reach the plant).

About 10 minutes on 2 cores.  The machine is shared and noisy: compare ratios within one run.
Writes what it prints to ``docs/results/benchmarks.md``, with the command, the commit, the date and
the machine in its header.

    python benchmarks/compare.py
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from cosim.commands.bench import lockstep_overhead, one_fmu
from cosim.filter import grid_values, sweep
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
PAPER, PAPER_DC = ROOT / "scenarios" / "paper.yaml", ROOT / "scenarios" / "paper_dc.yaml"
FLAT = ROOT / "scenarios" / "flat.yaml"
GOALS = {"plant_2w_s": 15.0, "fast_2w_s": 5.0, "lockstep": 1.05, "dask": 0.15, "trial": 1.3}
# a gait the DC robot walks (docs/results/agreement.md), at the scenario's own (xed, xsd)
WALKING = ["gait.cycle_time=6", "gait.step_length=0.06", "gait.double_support_fraction=0.2", "gait.feet=flat",
           "gait.cycles=2", "plant.gif=false"]


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores ({model}), Python {platform.python_version()}"


def git_commit() -> str:
    """The commit of the code being measured, "+changes" if the work tree differs from it."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True).stdout.strip()
        return out.stdout.strip() + ("+changes" if dirty else "") if out.returncode == 0 else "unknown"
    except OSError:
        return "unknown"


def candidates_of(scenario, resolution: float | None = None) -> list[tuple[float, float]]:
    grid = grid_values(scenario["gait"]["step_length"], resolution or scenario["filter"]["resolution"])
    return [(float(a), float(b)) for a in grid for b in grid]


def timed_sweep(scenario, candidates, **kw) -> float:
    start = time.perf_counter()
    sweep(scenario, candidates, progress=False, **kw)
    return time.perf_counter() - start


def peers() -> None:
    print("1. one FMU, 1 ms steps: our master against fmpy.simulate_fmu and libcosimpy (the SMA joint's own "
          "RK4 at its converged 0.1 ms substep dominates its time; the DC joint has no states, so its time is "
          "the masters' own)")
    for model in ("SMAJointActuator", "DCMotorJoint"):
        fmu = ROOT / "fmus" / f"{model}.fmu"
        for steps in (1_000, 10_000, 100_000):
            r = one_fmu(fmu, steps)
            line = (f"   {model} {steps:>7} steps: ours {r.ours_s:.3f} s, simulate_fmu {r.simulate_fmu_s:.3f} s "
                    f"({r.simulate_fmu_s / r.ours_s:.2f} x ours)")
            if r.libcosim_s is not None:
                line += f", libcosimpy {r.libcosim_s:.3f} s ({r.libcosim_s / r.ours_s:.2f} x ours)"
            print(line)


def lockstep() -> None:
    print("2. lockstep overhead: co-simulation / (PyBullet alone + FMUs alone)")
    for label, path, steps in (("explicit coupling, DC joints (paper_dc, 0.25 ms)", PAPER_DC, 8000),
                               ("implicit coupling, SMA joints (paper, 0.25 ms, exchanging every 1 ms)", PAPER,
                                8000)):
        r = lockstep_overhead(path, steps)
        print(f"   {label}, {r.steps} steps: {r.cosim_s:.3f} s / ({r.pybullet_alone_s:.3f} + "
              f"{r.fmus_alone_s:.3f}) s = {r.ratio:.3f} (goal <= {GOALS['lockstep']}); the two replays in "
              f"turn {r.replays_in_turn_s:.3f} s, the master's own share {r.master_ratio:.3f}; the replays "
              f"end {r.replay_drift:.1e} from the co-simulation's robot")


def grids() -> dict[str, float]:
    print("3. the paper's grid, 1 and 2 workers")
    walls = {}
    cases = (("fast path (paper.yaml)", load(PAPER), "fast", GOALS["fast_2w_s"]),
             ("plant mode (paper_dc.yaml --plant)", load(PAPER_DC, ["filter.real_trajectory=plant"]), "plant",
              GOALS["plant_2w_s"]))
    for label, scenario, key, goal in cases:
        candidates = candidates_of(scenario)
        one, two = (timed_sweep(scenario, candidates, workers=w) for w in (1, 2))
        walls[key] = two
        print(f"   {label}: {len(candidates)} candidates, 1 worker {one:.1f} s, 2 workers {two:.1f} s "
              f"(goal {goal:.0f} s: ratio {two / goal:.2f}); parallel efficiency {one / (2 * two) * 100:.0f} %")
    return walls


def dask_overhead(repeats: int = 2) -> None:
    from dask.distributed import Client, LocalCluster

    from cosim.filter.candidate import evaluate_candidate
    from cosim.filter.sweep import absolute_fmus

    # the full grid (8 s of work): on the 7 x 7 grid's 2 s the cluster's per-task latency and the
    # order its scheduler hands out the 31 heavy candidates dominated and varied (+1 to +64 %)
    scenario = load(PAPER)
    candidates = candidates_of(scenario)
    pools, dasks = [], []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        # every worker warm, as the pool's forked workers start from this warm process: the
        # default candidate (all its stages) run once on each
        with Client(cluster.scheduler_address) as client:
            client.run(evaluate_candidate, absolute_fmus(scenario.data), scenario.source, scenario.xed, scenario.xsd)
        # interleaved repeats, the best of each: one run of either moves by 15-30 % on this shared
        # machine, as much as the goal (single runs gave +11 to +42 %, and -6 to -1 % once)
        for _ in range(repeats):
            pools.append(timed_sweep(scenario, candidates, executor="pool", workers=2))
            dasks.append(timed_sweep(scenario, candidates, executor="dask", scheduler=cluster.scheduler_address))
    pool, dask = min(pools), min(dasks)
    print(f"4. Dask (loopback LocalCluster, 2 workers) against the process pool (2 workers), fast path, "
          f"{len(candidates)} candidates, best of {repeats} interleaved: {dask:.1f} s against {pool:.1f} s -> "
          f"overhead {(dask / pool - 1) * 100:+.0f} % (goal <= {GOALS['dask'] * 100:.0f} %); runs: Dask "
          f"{' '.join(f'{t:.1f}' for t in dasks)} s, pool {' '.join(f'{t:.1f}' for t in pools)} s")


def scaling(thirteen_s: float) -> None:
    print("5. growth of the fast path's time (2 workers)")
    scenario = load(PAPER)
    times = {}
    for n, resolution in ((7, 0.01), (13, None), (25, 0.0025)):
        times[n] = thirteen_s if resolution is None else timed_sweep(scenario, candidates_of(scenario, resolution), workers=2)
    print("   grid:  " + ", ".join(f"{n} x {n} ({n * n}) {t:.1f} s ({t / (n * n) * 1000:.0f} ms a candidate)"
                                   for n, t in times.items()))
    # Longer patterns of this robot fail the planned-ZMP check on the whole 7 x 7 grid, so a grid
    # time would only measure the pattern stage: time one candidate's stages instead (the stages
    # run whatever the margin says), on the flat-footed gait, which ideal tracking walks to its end
    # (the paper's best falls in its first steps, which would end the torque stage early)
    print("   pattern length, scenarios/flat.yaml's candidate's stages (one process):")
    for cycles in (2.5, 5.0, 10.0):
        stages = one_candidate_stages(load(FLAT, [f"gait.cycles={cycles}"]))
        print(f"     {cycles:>4g} steps: " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items())
              + f"; total {sum(stages.values()):.2f} s")


def one_candidate_stages(scenario) -> dict[str, float]:
    from cosim.actuation.spec import actuator_specs
    from cosim.filter.candidate import (CandidateDetail, CandidateResult, Context, real_stage, sizing_stage,
                                        torque_stage)
    from cosim.model.setup import pattern_of, setup

    clock = {}
    start = time.perf_counter()
    ctx = Context(setup(scenario), actuator_specs(scenario["actuators"]))
    pattern = pattern_of(ctx.setup, scenario.xed, scenario.xsd)
    clock["pattern"] = time.perf_counter() - start
    result = CandidateResult(xed_m=scenario.xed, xsd_m=scenario.xsd)
    start = time.perf_counter()
    table = torque_stage(ctx.setup, pattern, result)
    clock["torques"] = time.perf_counter() - start
    start = time.perf_counter()
    sizing, parameters = sizing_stage(ctx, table, result)
    try:
        real_stage(ctx, pattern, table, parameters, CandidateDetail(pattern, table, sizing), result)
    except Exception:  # noqa: BLE001  (the stage's verdict, e.g. a sole in the floor, comes after its work)
        pass
    clock["sizing and actuators"] = time.perf_counter() - start
    return clock


def design_trials(trials: int = 16) -> None:
    import tempfile

    from cosim.filter.design import design, evaluate_trial

    print("6. cosim design's trials")
    start = time.perf_counter()
    outcome = evaluate_trial(str(PAPER_DC), WALKING, "plan")
    trial = time.perf_counter() - start
    alone = lockstep_overhead(PAPER_DC, 10**9, WALKING + ["filter.real_trajectory=plant"], repeats=1)
    print(f"   one trial (paper_dc, {' '.join(WALKING[:4])}): {outcome.stage}, {trial:.1f} s for every stage "
          f"({', '.join(f'{k} {v:.1f} s' for k, v in outcome.timing.items())}) against PyBullet alone replaying "
          f"its {alone.steps} steps' torques {alone.pybullet_alone_s:.1f} s: ratio {trial / alone.pybullet_alone_s:.2f} "
          f"(goal <= {GOALS['trial']}); the lockstep itself {alone.cosim_s:.1f} s")
    with tempfile.TemporaryDirectory() as tmp:
        screened = design(load(PAPER_DC, ["design.seed=3"]), Path(tmp) / "study", trials=40, workers=2,
                          progress=False).trials
    share = screened.stage.isin(["invalid", "unreachable", "plan", "fast"]).mean()
    print(f"   the screen settles {share * 100:.0f} % of {len(screened)} trials without the plant (paper_dc's "
          "default space, the plan as its screen)")
    # the efficiency on trials that reach the plant: (xed, xsd) at the walking gait, where most do
    space = '{"control.xed": {"low": 0, "high": 0.03}, "control.xsd": {"low": 0, "high": 0.03}}'
    walls, frames = {}, {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            scenario = load(PAPER_DC, WALKING + ["design.seed=3", f"design.space={space}"])
            begin = time.perf_counter()
            run = design(scenario, Path(tmp) / "study", trials=trials, workers=workers, progress=False)
            walls[workers], frames[workers] = time.perf_counter() - begin, run.trials
    stages = {w: ", ".join(f"{n} {s}" for s, n in f.stage.value_counts().items()) for w, f in frames.items()}
    print(f"   a study of {trials} trials over (xed, xsd) at that gait: 1 worker {walls[1]:.1f} s ({stages[1]}), "
          f"2 workers {walls[2]:.1f} s ({stages[2]}); parallel efficiency {walls[1] / (2 * walls[2]) * 100:.0f} % "
          "(the two draw different trials: compare the stages)")


class _Tee:
    """Standard output, also kept for the page."""

    def __init__(self, stream):
        self.stream, self.lines = stream, []

    def write(self, text):
        self.lines.append(text)
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()


PAGE = ROOT / "docs" / "results" / "benchmarks.md"


def page(output: str, commit: str) -> str:
    goals = (f"the plant grid with 2 workers within {GOALS['plant_2w_s']:g} s, the fast path's within "
             f"{GOALS['fast_2w_s']:g} s, the lockstep overhead at most {GOALS['lockstep']:g}, Dask within "
             f"{GOALS['dask'] * 100:g} % of the process pool, a design trial within {GOALS['trial']:g} x "
             "PyBullet alone")
    return "\n".join(["# Speed benchmarks", "",
                      f"Generated by `python benchmarks/compare.py` at commit {commit} on {datetime.date.today().isoformat()}, "
                      f"{machine()}. Do not edit by hand: run the command again. The machine is shared and noisy: "
                      "compare the ratios within one run.", "",
                      f"Goals: {goals}.", "", "```", output.rstrip("\n"), "```", ""])


def main() -> None:
    os.chdir(ROOT)
    commit = git_commit()  # the code that is measured (taken before it runs)
    start = time.perf_counter()
    tee = _Tee(sys.stdout)
    sys.stdout = tee
    try:
        print(f"cosim benchmarks/compare.py, {datetime.date.today()}, {machine()}")
        peers()
        lockstep()
        walls = grids()
        dask_overhead()
        scaling(walls["fast"])
        design_trials()
        print(f"total {time.perf_counter() - start:.0f} s")
    finally:
        sys.stdout = tee.stream
    PAGE.write_text(page("".join(tee.lines), commit))
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
