"""cosim: the walking-pattern filter of Tarkesh Esfahani & Elahinia for SMA-actuated bipeds.

The Python interface (``cosim/api.py``): ``load_scenario``, ``pattern``, ``simulate``,
``run_filter``; see the documentation's "From Python" (docs/usage.md)."""

__version__ = "0.1.0"

from .api import (DesignResult, FilterResult, SimulationResult, design, load_scenario, pattern,  # noqa: E402
                  run_filter, simulate)

__all__ = ["DesignResult", "FilterResult", "SimulationResult", "design", "load_scenario", "pattern", "run_filter",
           "simulate", "__version__"]
