"""The walking-pattern filter (the paper's Fig 5): candidates, sweep, journal, outputs, speed limit."""

from .candidate import CandidateResult, Status, evaluate_candidate, grid_values
from .report import best_of
from .run import FAILED_EXIT, TOO_FAST_EXIT, TooFast, run_filter
from .speed_limit import speed_limit, with_cycle_time
from .sweep import absolute_fmus, sweep

__all__ = ["CandidateResult", "FAILED_EXIT", "Status", "TOO_FAST_EXIT", "TooFast", "absolute_fmus", "best_of", "evaluate_candidate",
           "grid_values", "run_filter", "speed_limit", "sweep", "with_cycle_time"]
