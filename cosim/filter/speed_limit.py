"""``cosim speed-limit``: bisect the cycle time for the shortest one at which the filter still
finds a stable pattern with the scenario's actuators."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..actuation.spec import actuator_specs
from ..errors import UserError
from ..model.setup import setup
from ..outputs import files
from ..scenario import Scenario, validate
from .run import TooFast, any_stable, run_filter


def with_cycle_time(scenario: Scenario, cycle_time: float) -> Scenario:
    data = json.loads(json.dumps(scenario.data))
    data["gait"]["cycle_time"] = float(cycle_time)
    return validate(data, scenario.source)


def search_bounds(scenario: Scenario) -> tuple[float, float]:
    """The bracket the bisection starts from, both ends checked before anything runs: the
    shortest cycle time below the longest, and a gait each can set up (a step phase too short
    for the sample rate is refused naming the bound)."""
    sl = scenario["filter"]["speed_limit"]
    lo, hi = sl["min_cycle_time"], sl["max_cycle_time"] or scenario["gait"]["cycle_time"]
    hi_key = "filter.speed_limit.max_cycle_time" if sl["max_cycle_time"] else "gait.cycle_time"
    if not lo < hi:
        raise UserError(f"{scenario.source}: filter.speed_limit.min_cycle_time: {lo:g} s is not below the longest "
                        f"cycle time to try, {hi:g} s ({hi_key})")
    for key, cycle_time in (("filter.speed_limit.min_cycle_time", lo), (hi_key, hi)):
        try:
            setup(with_cycle_time(scenario, cycle_time))
        except UserError as exc:
            raise UserError(f"{key} = {cycle_time:g} s: {exc}") from None
    return lo, hi


def speed_limit(scenario: Scenario, out: Path, **kw) -> dict:
    actuator_specs(scenario["actuators"])  # every mapping checked before any candidate runs
    sl = scenario["filter"]["speed_limit"]
    lo, hi = search_bounds(scenario)
    log = []
    ok_hi = any_stable(with_cycle_time(scenario, hi), **kw)
    log.append({"cycle_time_s": hi, "stable": ok_hi})
    if not ok_hi:
        raise TooFast(f"no stable pattern even at the longest cycle time tried, Tc = {hi:g} s "
                      "(raise filter.speed_limit.max_cycle_time or change the actuators)")
    ok_lo = any_stable(with_cycle_time(scenario, lo), **kw)
    log.append({"cycle_time_s": lo, "stable": ok_lo})
    if ok_lo:
        hi = lo
    while hi - lo > sl["tolerance"] and not ok_lo:
        mid = 0.5 * (lo + hi)
        ok = any_stable(with_cycle_time(scenario, mid), **kw)
        log.append({"cycle_time_s": mid, "stable": ok})
        print(f"Tc = {mid:.3f} s: {'a stable pattern' if ok else 'no stable pattern'}", file=sys.stderr)
        if ok:
            hi = mid
        else:
            lo = mid
    summary = run_filter(with_cycle_time(scenario, hi), out, progress=False, **kw)
    summary["speed_limit"] = {"cycle_time_s": hi, "unstable_below_s": None if ok_lo else lo,
                              "tolerance_s": sl["tolerance"], "bisection": log}
    files.write_json(Path(out) / "summary.json", summary)
    return summary
