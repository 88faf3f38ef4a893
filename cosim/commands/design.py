"""``cosim design``: the search, and the verdict it prints (exit 0: a design walks; 3: none did)."""

from __future__ import annotations

from collections import Counter

from ..filter.design import design
from ..filter.run import TOO_FAST_EXIT


def main(args, scenario_loader) -> int:
    scenario = scenario_loader(args, [])
    run = design(scenario, args.out, trials=args.trials, timeout=args.timeout, workers=args.workers,
                 resume=args.resume, progress=not args.quiet, executor=args.executor, scheduler=args.scheduler)
    counts = ", ".join(f"{n} {stage}" for stage, n in Counter(run.trials["stage"]).most_common()) if len(run.trials) else "none"
    if run.pareto.empty:
        print(f"NO WALK: none of the {len(run.trials)} trials walks in the full co-simulation ({counts}); "
              f"outputs in {args.out}")
        return TOO_FAST_EXIT
    best = run.pareto.iloc[0]
    print(f"fastest walk: {best['speed_m_s'] * 100:.2f} cm/s (trial {int(best['number'])}: "
          f"Tc = {best.get('gait.cycle_time', scenario['gait']['cycle_time']):.3g} s, "
          f"Ds = {best.get('gait.step_length', scenario['gait']['step_length']) * 100:.3g} cm), windowed margin "
          f"{best['margin_m'] * 1000:.2f} mm; {len(run.pareto)} on the Pareto front of {len(run.trials)} trials "
          f"({counts}); outputs in {args.out}, its scenario in {args.out}/best/trial_{int(best['number'])}.yaml")
    return 0
