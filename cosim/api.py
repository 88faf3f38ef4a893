"""The Python interface: the commands' jobs, returning tables (pandas DataFrames) and typed results
instead of writing files; files are written only when ``out`` is given.

    import cosim
    s = cosim.load_scenario("paper", {"gait.cycle_time": 6.0})
    plan = cosim.pattern(s)                      # the planned pattern, one row per sample
    sim = cosim.simulate(s, overrides={"plant.mode": "ideal"})
    sim.trace[["time", "base_x", "margin"]]      # the co-simulation's trace
    result = cosim.run_filter(s, workers=2)
    result.verdict, result.best, result.surface  # "too_fast", None, the 13 x 13 surface
"""

from __future__ import annotations

import copy
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd

from .outputs.files import output_folder
from .scenario import Scenario, apply_override, load, parse_override, resolve_fmus, validate

__all__ = ["load_scenario", "pattern", "simulate", "run_filter", "design", "SimulationResult", "FilterResult",
           "DesignResult"]

Overrides = Sequence[str] | Mapping[str, Any]


OVERRIDE = "override"  # how a message names an override given in Python (the CLI's is --set)


def load_scenario(source: str | Path | Mapping[str, Any] | Scenario, overrides: Overrides = ()) -> Scenario:
    """A validated scenario from a YAML file, a shipped scenario's name (``"paper"``), a dict (as
    the YAML would give it; FMU paths relative to the working directory) or a scenario, with
    ``overrides``: ``["gait.cycle_time=6"]`` as on the command line, or ``{"gait.cycle_time": 6}``.
    Bad input raises ``cosim.errors.UserError`` with the one-line message the commands print."""
    if isinstance(source, Scenario):
        source = source.data
    if isinstance(source, Mapping):
        data = copy.deepcopy(dict(source))
        items = _override_items(overrides)
        for parts, value in items:
            apply_override(data, parts, value, OVERRIDE)
        scenario = validate(data, "<dict>", None, frozenset(tuple(parts) for parts, _ in items), OVERRIDE)
        resolve_fmus(scenario.data, Path.cwd(), set(), "<dict>", {}, OVERRIDE)
        return scenario
    return load(source, _override_texts(overrides), OVERRIDE)


def _override_items(overrides: Overrides) -> list[tuple[list[str], Any]]:
    if isinstance(overrides, Mapping):
        return [(key.split("."), value) for key, value in overrides.items()]
    return [parse_override(text, OVERRIDE) for text in overrides]


def _override_texts(overrides: Overrides) -> list[str]:
    if isinstance(overrides, Mapping):
        return [f"{key}={json.dumps(value)}" for key, value in overrides.items()]
    return list(overrides)


def _scenario(scenario, overrides: Overrides) -> Scenario:
    if overrides or not isinstance(scenario, Scenario):
        return load_scenario(scenario, overrides)
    return scenario


def pattern(scenario: Scenario | str | Path | Mapping, xed: float | None = None, xsd: float | None = None,
            overrides: Overrides = (), out: Path | None = None) -> pd.DataFrame:
    """The planned walking pattern for (xed, xsd) (default: the scenario's ``control``): one row per
    sample, the columns of ``cosim pattern``'s trace.csv (SI units: s, m, rad).  With ``out``,
    also everything ``cosim pattern`` writes there."""
    from .model.setup import requested_pattern

    scenario = _scenario(scenario, overrides)
    s, plan, xed, xsd = requested_pattern(scenario, xed, xsd)
    if out is not None:
        from .outputs.pattern import write_pattern_outputs

        with output_folder(Path(out)):
            write_pattern_outputs(Path(out), s, plan, xed, xsd)
    return pd.DataFrame(plan.columns)


@dataclass(frozen=True)
class SimulationResult:
    """A co-simulation of one pattern: ``trace`` (simulation.csv's table: one row per output sample),
    ``summary`` (summary.json's ``simulation`` section), ``sizing`` (one row per wire actuator)."""

    trace: pd.DataFrame
    summary: dict
    sizing: pd.DataFrame

    @property
    def fallen(self) -> bool:
        return bool(self.summary["fallen"])


def simulate(scenario: Scenario | str | Path | Mapping, xed: float | None = None, xsd: float | None = None,
             overrides: Overrides = (), out: Path | None = None, isolated: bool = True) -> SimulationResult:
    """One pattern on the PyBullet biped, driven by the scenario's actuator FMUs (sized from the
    pattern's torques) or ideally tracked (``plant.mode: ideal``).  With ``out``, also everything
    ``cosim simulate`` writes there (figures, GIF, URDF).

    ``isolated`` (the default): the FMU code runs in a child process this one watches, as the
    command line's does, so a crashing or hanging FMU raises ``cosim.errors.FmuCrash`` here and
    the caller (a notebook's kernel) lives.  An FMU that fails its step raises
    ``cosim.fmi.instance.FmuRunError``; a fall is a result (``fallen``)."""
    from .pipeline import run_simulation, simulate as write_simulation, simulate_watched
    from .errors import FmuCrash
    from .filter.isolation import call_watched, candidate_timeout
    from .fmi.instance import FmuRunError

    scenario = _scenario(scenario, overrides)

    def checked(summary: dict) -> dict:
        if summary["status"] in ("fmu_crash", "fmu_timeout"):
            raise FmuCrash(f"{summary['status']}: {summary['reason']}")
        if summary["status"].startswith("fmu error"):
            raise FmuRunError(summary["status"])
        return summary

    if out is not None:
        with output_folder(Path(out)):
            (simulate_watched if isolated else write_simulation)(scenario, Path(out), xed, xsd)
        summary = checked(json.loads((Path(out) / "summary.json").read_text())["simulation"])
        frame = pd.read_csv(Path(out) / "simulation.csv")
        sizing = pd.DataFrame(list(summary["actuators"].values()))
        return SimulationResult(frame, summary, sizing)
    with tempfile.TemporaryDirectory(prefix="cosim-api-") as tmp:  # PyBullet reads the URDF from a file
        if isolated:
            watched = call_watched(run_simulation, (scenario, Path(tmp), xed, xsd, False),
                                   candidate_timeout(scenario.data))
            if watched.error is not None:
                raise watched.error
            if watched.status is not None:
                raise FmuCrash(f"{watched.status.value}: {watched.reason}")
            sim = watched.value
        else:
            sim = run_simulation(scenario, Path(tmp), xed, xsd, frames=False)
    checked(sim.summary["simulation"])
    sizing = pd.DataFrame([v.as_row() for v in sim.sizing.values()])
    return SimulationResult(sim.frame(), sim.summary["simulation"], sizing)


@dataclass(frozen=True)
class FilterResult:
    """The filter's sweep: ``surface`` (surface.csv: one row per candidate), ``verdict`` (``ok``,
    ``too_fast`` or ``failed``), ``best`` (the best candidate's summary, or None) and ``summary``
    (summary.json)."""

    surface: pd.DataFrame
    verdict: str
    best: dict | None
    summary: dict


def run_filter(scenario: Scenario | str | Path | Mapping, overrides: Overrides = (), out: Path | None = None,
               workers: int | None = None, plant: bool = False, progress: bool = False) -> FilterResult:
    """The whole filter over the scenario's (xed, xsd) grid.  ``plant``: judge each candidate by the
    full co-simulation.  With ``out``, everything ``cosim run`` writes is there (and the sweep can
    be resumed from the command line); without, a temporary folder holds the sweep's journal."""
    from .filter.run import run_filter as run

    extra = {"filter.real_trajectory": "plant", "plant.gif": False} if plant else {}
    scenario = _scenario(scenario, _override_texts(overrides) + _override_texts(extra))

    def result(folder: Path) -> FilterResult:
        summary = run(scenario, folder, workers=workers, progress=progress)
        return FilterResult(pd.read_csv(folder / "surface.csv"), summary["verdict"], summary.get("best"), summary)

    if out is not None:
        with output_folder(Path(out)):
            return result(Path(out))
    with tempfile.TemporaryDirectory(prefix="cosim-api-") as tmp:
        return result(Path(tmp) / "run")


@dataclass(frozen=True)
class DesignResult:
    """``cosim design``'s study: ``trials`` (trials.csv: every trial, its values, the stage it
    reached, its objectives and why it stopped), ``pareto`` (pareto.csv: the feasible trials no
    other beats on every objective, fastest first) and the ``objectives``' names."""

    trials: pd.DataFrame
    pareto: pd.DataFrame
    objectives: list


def design(scenario: Scenario | str | Path | Mapping, overrides: Overrides = (), out: Path | None = None,
           trials: int | None = None, timeout: float | None = None, workers: int | None = None,
           resume: bool = False, progress: bool = False, executor: str = "process",
           scheduler: str | None = None) -> DesignResult:
    """The search of ``cosim design`` over the scenario's ``design.space`` (Optuna, the study in
    ``out/study.db``; without ``out`` in a temporary folder, discarded afterwards); ``executor``
    ``dask`` runs its workers on the Dask cluster at ``scheduler``."""
    from .filter.design import design as run

    scenario = _scenario(scenario, overrides)

    def result(folder: Path) -> DesignResult:
        r = run(scenario, folder, trials=trials, timeout=timeout, workers=workers, resume=resume, progress=progress,
                executor=executor, scheduler=scheduler)
        return DesignResult(r.trials, r.pareto, r.objectives)

    if out is not None:
        with output_folder(Path(out)):
            return result(Path(out))
    with tempfile.TemporaryDirectory(prefix="cosim-api-") as tmp:
        return result(Path(tmp) / "design")
