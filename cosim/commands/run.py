"""``cosim run`` and ``cosim speed-limit``: the filter, and the verdict it prints."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..errors import UserError
from ..filter.candidate import JUDGES
from ..filter import FAILED_EXIT, TOO_FAST_EXIT, run_filter, speed_limit

HOLD_ENV = "COSIM_HOLD_SWEEP"


def sweep_hold(spec: str | None):
    """An observer that holds the sweep, for a test (or a person) that must interrupt it at a known
    point: ``COSIM_HOLD_SWEEP=N:PATH`` stops the parent after the N-th journaled candidate, writes
    PATH to say so and waits there (up to 10 minutes) for Ctrl-C or SIGTERM.  None: no hold."""
    if not spec:
        return None
    count, _, path = spec.partition(":")
    if not count.isdigit() or not path:
        raise UserError(f"{HOLD_ENV}={spec!r}: expected N:PATH")
    seen = [0]

    def hold(_result) -> None:
        seen[0] += 1
        if seen[0] == int(count):
            Path(path).write_text(f"{seen[0]}\n")
            deadline = time.monotonic() + 600.0
            while time.monotonic() < deadline:
                time.sleep(0.05)
    return hold


def main(args, scenario_loader) -> int:
    scenario = scenario_loader(args, ["filter.real_trajectory=plant"] if getattr(args, "plant", False) else [])
    if args.command == "speed-limit":
        summary = speed_limit(scenario, args.out, workers=args.workers)
        best = summary["best"]
        print(f"speed limit: Tc = {summary['speed_limit']['cycle_time_s']:.3f} s (best xed = {best['xed_m'] * 100:.1f} cm, "
              f"xsd = {best['xsd_m'] * 100:.1f} cm, real margin {best['margin_real_m'] * 1000:.2f} mm); outputs in {args.out}")
        return 0
    summary = run_filter(scenario, args.out, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                         resume=args.resume, progress=not args.quiet, on_result=sweep_hold(os.environ.get(HOLD_ENV)))
    counts = ", ".join(f"{v} {k}" for k, v in summary["counts"].items() if v)
    if summary["verdict"] == "failed":
        print(f"FAILED: {summary['message']} ({counts}); outputs in {args.out}")
        return FAILED_EXIT
    if summary["best"] is None:
        print(f"TOO FAST: {summary['message']} ({counts}); outputs in {args.out}; "
              "`cosim speed-limit` finds the shortest cycle time that works")
        return TOO_FAST_EXIT
    b = summary["best"]
    print(f"best: xed = {b['xed_m'] * 100:.1f} cm, xsd = {b['xsd_m'] * 100:.1f} cm, min ZMP margin "
          f"{b['margin_planned_m'] * 1000:.2f} mm planned, {b['margin_real_m'] * 1000:.2f} mm real "
          f"(judged by the {JUDGES[summary['real_trajectory']]}; {counts}); "
          f"outputs in {args.out}")
    return 0
