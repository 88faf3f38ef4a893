"""``cosim run``: the whole filter over the scenario's (xed, xsd) grid, with its outputs."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..actuation.spec import actuator_specs
from ..errors import UserError
from ..scenario import Scenario
from .candidate import CandidateResult, Status, candidate_key, grid_values
from .journal import open_sweep
from .report import best_of, write_filter_outputs
from .sweep import check_executor, sweep

TOO_FAST_EXIT = 3
FAILED_EXIT = 5  # no candidate that reached the actuators could be evaluated (FMU errors)


class TooFast(UserError):
    exit_code = TOO_FAST_EXIT


def grid_candidates(scenario: Scenario) -> list[tuple[float, float]]:
    grid = grid_values(scenario["gait"]["step_length"], scenario["filter"]["resolution"])
    return [(float(a), float(b)) for a in grid for b in grid]


class _BestKeeper:
    """Keeps the detail of the best stable candidate seen so far, and only that one."""

    def __init__(self):
        self.best: CandidateResult | None = None
        self.detail = None

    def see(self, result: CandidateResult) -> None:
        if result.detail is None:
            return
        if self.best is None or (result.margin_real_m, -result.xed_m, -result.xsd_m) > \
                (self.best.margin_real_m, -self.best.xed_m, -self.best.xsd_m):
            self.best = result
        detail, result.detail = result.detail, None
        if self.best is result:
            self.detail = detail

    def detail_for(self, best: CandidateResult | None):
        if best is None or self.best is None or best.key != self.best.key:
            return None
        return self.detail


def run_filter(scenario: Scenario, out: Path, *, executor: str = "process", workers: int | None = None,
               scheduler: str | None = None, resume: bool = False, progress: bool = True,
               on_result: Callable[[CandidateResult], None] | None = None) -> dict:
    """The whole filter, with its outputs in ``out``.  ``on_result`` (an observer) sees each
    candidate's result after the journal has saved it."""
    out = Path(out)
    check_executor(executor, workers, scheduler)  # before the sweep's folder is touched
    specs = actuator_specs(scenario["actuators"])  # every mapping checked before any candidate runs
    fmus = {}
    for spec in specs.values():
        for model in filter(None, (spec.interface, spec.standalone)):
            fmus[str(model.path.resolve())] = model.sha256
    candidates = grid_candidates(scenario)
    grid = grid_values(scenario["gait"]["step_length"], scenario["filter"]["resolution"]).tolist()
    journal = open_sweep(out, scenario, grid, resume, fmus)
    known = journal.read() if resume else {}
    todo = [c for c in candidates if candidate_key(*c) not in known]
    keeper = _BestKeeper()

    def finished(result: CandidateResult) -> None:
        keeper.see(result)
        journal.append(result)
        if on_result is not None:
            on_result(result)

    results = list(known.values())
    results += sweep(scenario, todo, executor=executor, workers=workers, scheduler=scheduler, on_result=finished,
                     progress=progress, done_before=len(candidates) - len(todo), total=len(candidates),
                     keep_detail=True)
    wanted = {candidate_key(*c) for c in candidates}
    results = [r for r in results if r.key in wanted]
    best = best_of(results)
    return write_filter_outputs(scenario, out, results, keeper.detail_for(best))


def any_stable(scenario: Scenario, **kw) -> bool:
    results = sweep(scenario, grid_candidates(scenario), progress=False, **kw)
    return any(r.status is Status.STABLE for r in results)
