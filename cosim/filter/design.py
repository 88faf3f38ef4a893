"""``cosim design``: the fastest walk these actuators can make, found by a search over the gait
and the actuators (Optuna) and confirmed in the full co-simulation.

A trial is one configuration: the scenario with the values the sampler chose for the keys of its
``design.space``.  It is screened cheaply, then judged:

1. the scenario's own checks (the schema's bounds, xed and xsd within Ds/2): ``invalid``;
2. the plan: reachable (``unreachable``) and planned stable (``plan``), under the scenario's
   support rule;
3. with ``design.screen: fast``, the filter's fast path (``fast``);
4. the full co-simulation (``plant``): first the pattern's ideal tracking, whose torques size
   the actuators (a fall there is ``ideal``: no actuator can walk that gait), then the actuators
   in the loop; for actuators with no wire to size, the actuators in the loop first, and ideal
   tracking only after a fall, to tell ``ideal`` from ``plant`` (``filter.candidate``).  Judged
   by the walk's one verdict (``cosim.model.verdict``), and for
   wire actuators every traced temperature at or below the limit and every stress at or below
   the rated one.  Only a trial that passes it is *feasible* and enters the Pareto front.

Objectives: walking speed Ds / Tc (m/s, up), the walk's windowed ZMP margin (m, up), and for wire
actuators the electrical energy per metre walked (J/m, down).  Infeasible trials are reported to
the sampler through Optuna's constraints (a positive violation), so that it learns where the
feasible region is without their objectives counting.

Storage: Optuna's RDB storage on SQLite in ``DIR/study.db`` (``optuna-dashboard DIR/study.db``
shows it); ``--resume`` continues it.  Workers are processes on this machine sharing that storage;
each trial's evaluation runs in a watched child (``isolation.call_watched``), so a crashing FMU
ends only its trial, and a worker killed outright leaves its trial to the storage's heartbeat,
which marks it failed when the study next runs (or, killed before its first heartbeat, to the
resume's own check, ``_fail_unbeaten``).
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..model.verdict import MIN_MARGIN, SLIP_LIMIT, TILT_LIMIT, margin_holds, margin_reason
from ..scenario import Scenario, ScenarioError, load

LOG = logging.getLogger(__name__)
STAGES = ("invalid", "unreachable", "plan", "ideal", "fast", "plant", "feasible")
OBJECTIVES = ("speed_m_s", "margin_m", "energy_J_per_m")
DIRECTIONS = {"speed_m_s": "maximize", "margin_m": "maximize", "energy_J_per_m": "minimize"}
DEFAULT_SPACE = {
    "gait.cycle_time": {"low": 3.0, "high": 20.0, "log": True},
    "gait.step_length": {"low": 0.04, "high": 0.12},
    "gait.double_support_fraction": {"low": 0.15, "high": 0.4},
    "gait.feet": {"choices": ["rolling", "flat"]},
    "control.xed": {"low": 0.0, "high": 0.5, "scale": "gait.step_length"},
    "control.xsd": {"low": 0.0, "high": 0.5, "scale": "gait.step_length"},
}
SAMPLERS = ("tpe", "nsga2")
MARGIN_SCALE = 0.05  # m: the margin that grades an infeasible trial within its stage (Outcome.violation)
FALL_TIME_SCALE = 10.0  # s: the seconds stood that grade a fall halfway within its stage (Outcome.violation)
TILT_SCALE = 1.0  # rad: the turn past the verdict's limit that counts as MARGIN_SCALE (Outcome.shortfall)


class DesignError(ScenarioError):
    """A ``design:`` section that cannot be searched: one line naming the key."""


@dataclass(frozen=True)
class Dimension:
    key: str                      # the scenario key it sets (dotted)
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple | None = None
    scale: str | None = None      # another key whose value multiplies the sampled one

    def suggest(self, trial):
        if self.choices is not None:
            return trial.suggest_categorical(self.key, list(self.choices))
        return trial.suggest_float(self.key, self.low, self.high, log=self.log)


def search_space(scenario: Scenario) -> list[Dimension]:
    """The scenario's ``design.space`` (or the default one), each entry checked: a range with
    ``low`` < ``high`` (both > 0 for ``log``) or a non-empty set of ``choices``, on a key the
    schema knows, scaled only by another key of the space."""
    space = scenario["design"].get("space") or DEFAULT_SPACE
    dims = []
    for key, entry in space.items():
        where = f"design.space.{key}"
        if _key_schema(key) is None:
            raise DesignError(f"{where}: {key} is not a scenario key (see `cosim schema`)")
        if "choices" in entry:
            if any(k in entry for k in ("low", "high", "log", "scale")) or not entry["choices"]:
                raise DesignError(f"{where}: give either choices (non-empty) or low and high, not both")
            dims.append(Dimension(key, choices=tuple(entry["choices"])))
            continue
        if "low" not in entry or "high" not in entry:
            raise DesignError(f"{where}: a range needs low and high (or give choices)")
        low, high, log = float(entry["low"]), float(entry["high"]), bool(entry.get("log", False))
        if not low < high:
            raise DesignError(f"{where}: low {low:g} must be below high {high:g}")
        if log and low <= 0:
            raise DesignError(f"{where}: a log range needs low > 0 (got {low:g})")
        scale = entry.get("scale")
        if scale is not None and scale not in space:
            raise DesignError(f"{where}: scale {scale!r} is not a key of design.space")
        dims.append(Dimension(key, low, high, log, None, scale))
    return dims


def _key_schema(key: str) -> dict | None:
    """The schema of a dotted scenario key ({} below a free-form mapping such as an actuator's
    parameters), None if the schema has no such key."""
    from ..scenario import schema

    node = schema()
    for part in key.split("."):
        props = node.get("properties", {})
        if part in props:
            node = props[part]
        elif isinstance(node.get("additionalProperties"), dict) or node.get("additionalProperties") is True:
            return {}
        else:
            return None
    return node


def overrides_of(dims: list[Dimension], values: dict) -> list[str]:
    """The ``--set`` overrides of a trial's sampled values (scaled entries multiplied out)."""
    import json

    out = []
    for d in dims:
        value = values[d.key]
        if d.scale is not None:
            value = value * values[d.scale]
        out.append(f"{d.key}={json.dumps(value)}")
    return out


# ---------------------------------------------------------------- one trial

@dataclass
class Outcome:
    """What became of one trial: how far it got, why it stopped, its objectives."""

    stage: str
    reason: str = ""
    speed_m_s: float = float("nan")
    margin_m: float = float("nan")
    energy_J_per_m: float = float("nan")
    planned_margin_m: float = float("nan")
    lasted_s: float = float("nan")  # a walk that fell: the simulated time it stood, s
    slip_m: float = float("nan")    # a walk that ended: the largest slide of a loaded foot, m
    tilt_rad: float = float("nan")  # ... the largest turn of a supporting foot about the floor, rad
    sole_m: float = float("nan")    # ... the lowest a sole went (fast path; < 0: into the floor), m
    timing: dict = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.stage == "feasible"

    def violation(self) -> float:
        """Optuna's constraint (<= 0: feasible): how far the trial is from a walk.  The whole part
        counts the stages it fell short by (plant 0, fast 1, ideal 2, plan 3, unreachable 4,
        invalid 5: a gait that falls in ideal tracking cannot be walked by any actuator, so it is
        further from a walk than any gait that reached the actuators); the fraction grades it
        within its stage, so that the sampler is drawn from the trials that came nearest: a fall
        by the seconds it stood, t, as 1 - 0.49 t / (t + FALL_TIME_SCALE) (1 at once, towards
        0.51 for a long stand); a walk that ends but fails the verdict, or a wire past its limit,
        0.01 to 0.5 by its shortfall (``shortfall``: the furthest it went past any of the
        verdict's limits, in MARGIN_SCALE); a planned margin, 0.01 to 1 by the same scale.

        Seconds, not the share of the pattern: a falling delay walk falls at about the same phase
        of its gait whatever its cycle time, so the share favours the shortest patterns (the
        fastest gaits, furthest from what a slow actuator can walk), while the seconds stood
        grow with the cycle time (docs/design.md).  TPE ranks infeasible trials by this number,
        so only its order counts: FALL_TIME_SCALE sets no preference of its own."""
        if self.feasible:
            return 0.0
        short = float(len(STAGES) - 2 - STAGES.index(self.stage))
        if self.stage in ("plant", "ideal") and math.isfinite(self.lasted_s):
            stood = max(0.0, self.lasted_s)
            return short + 1.0 - 0.49 * stood / (stood + FALL_TIME_SCALE)
        top = 0.5 if self.stage == "plant" else 1.0
        return short + 0.01 + (top - 0.01) * min(1.0, self.shortfall())

    def shortfall(self) -> float:
        """How far past the walk's verdict (``cosim.model.verdict``) a walk that ended went, in
        MARGIN_SCALE: the largest of the ZMP outside the support, the slide past SLIP_LIMIT, the
        sole under the floor past SOLE_TOLERANCE (the floor's lengths) and the turn past
        TILT_LIMIT (over TILT_SCALE); 0 within all of them.  A walk rejected for a slide keeps its
        positive margin, and without its slide would grade as a walk on the edge of its support:
        a 12 mm slide is nearer a walk than a 22 mm one (the slower delay gaits slide less)."""
        from ..model.real_motion import SOLE_TOLERANCE

        margin = self.margin_m if math.isfinite(self.margin_m) else -MARGIN_SCALE  # (none: the worst)
        past = [max(0.0, MIN_MARGIN - margin) / MARGIN_SCALE]
        for value, limit, scale in ((self.slip_m, SLIP_LIMIT, MARGIN_SCALE), (-self.sole_m, SOLE_TOLERANCE, MARGIN_SCALE),
                                    (self.tilt_rad, TILT_LIMIT, TILT_SCALE)):
            if math.isfinite(value):
                past.append(max(0.0, value - limit) / scale)
        return max(past)


def _limits_violated(table: dict, scenario: Scenario) -> str:
    """A wire's traced temperature above its limit, or its stress above the rated one ('' if none)."""
    t_max = scenario["actuation"]["max_temperature"]
    s_max = scenario["actuation"]["max_stress"]
    for name, values in table.items():
        if name.endswith(".T_out") and np.nanmax(values) > t_max + 1e-9:
            return f"{name} reaches {np.nanmax(values):.1f} K (limit {t_max:g} K)"
        if name.endswith(".sigma_out") and np.nanmax(values) > s_max * (1 + 1e-9):
            return f"{name} reaches {np.nanmax(values) / 1e6:.0f} MPa (rated {s_max / 1e6:g} MPa)"
    return ""


def reports_power(specs) -> bool:
    """Whether any actuator FMU reports the electrical power into its wires (``power_out``, what
    ``cosim.model.energy`` integrates): then energy per metre is an objective."""
    from ..model.energy import POWER

    return any(spec.interface.has(POWER, "output") for spec in specs.values())


def _energy_per_metre(table: dict, walked: float, specs) -> float:
    """The actuators' electrical energy (``cosim.model.energy``: the integral of the power into
    the wires) per metre walked (J/m); NaN when no actuator reports its power (a DC motor, the
    delay and lag models)."""
    from ..model.energy import joint_energy

    energy = joint_energy(table, {j: spec.instance for j, spec in specs.items()}, 1.0)
    total = [e.electrical_J for e in energy.values() if e.electrical_J is not None]
    return sum(total) / walked if total and walked > 0 else float("nan")


def evaluate_trial(source: str, overrides: list[str], screen: str) -> Outcome:
    """Screen, then judge one configuration (see the module)."""
    from ..actuation.spec import actuator_specs
    from ..filter.candidate import Status, evaluate_candidate
    from ..filter.sweep import absolute_fmus
    from ..model.kinematics import UnreachableError
    from ..model.setup import pattern_of, setup
    from ..model.trajectory import PatternError

    timing = {}
    start = time.perf_counter()
    try:
        scenario = load(source, overrides)
        s = setup(scenario)
    except UserError as exc:
        return Outcome("invalid", str(exc), timing=timing)
    g = scenario["gait"]
    speed = g["step_length"] / g["cycle_time"]
    xed, xsd = scenario.xed, scenario.xsd
    try:
        planned = pattern_of(s, xed, xsd).min_margin()[0]
    except (UnreachableError, PatternError) as exc:
        return Outcome("unreachable", str(exc).splitlines()[0], speed_m_s=speed, timing=timing)
    timing["plan_s"] = time.perf_counter() - start
    if not margin_holds(planned):
        return Outcome("plan", margin_reason("the planned ZMP", planned),
                       speed_m_s=speed, margin_m=planned, planned_margin_m=planned, timing=timing)
    if screen == "fast":
        start = time.perf_counter()
        fast = evaluate_candidate(absolute_fmus(scenario.data), scenario.source, xed, xsd)
        timing["fast_s"] = time.perf_counter() - start
        if fast.status is not Status.STABLE:
            return Outcome(_stage_of(fast, "fast"), f"{fast.status.value}: {fast.reason}", speed_m_s=speed,
                           margin_m=fast.margin_real_m, planned_margin_m=planned, lasted_s=fast.lasted_s,
                           **_walked(fast, fast=True), timing=timing)
    start = time.perf_counter()
    plant = load(source, overrides + ["filter.real_trajectory=plant", "plant.gif=false"])
    result = evaluate_candidate(absolute_fmus(plant.data), plant.source, xed, xsd, keep_detail=True)
    timing["plant_s"] = time.perf_counter() - start
    if result.status is not Status.STABLE:
        return Outcome(_stage_of(result, "plant"), f"{result.status.value}: {result.reason}", speed_m_s=speed,
                       margin_m=result.margin_real_m, planned_margin_m=planned, lasted_s=result.lasted_s,
                       **_walked(result), timing=timing)
    table = result.detail.run.table
    violated = _limits_violated(table, plant)
    if violated:
        return Outcome("plant", violated, speed_m_s=speed, margin_m=result.margin_real_m, planned_margin_m=planned,
                       **_walked(result), timing=timing)
    walked = float(table["base_x"][-1] - table["base_x"][0])
    return Outcome("feasible", "", speed_m_s=speed, margin_m=result.margin_real_m,
                   energy_J_per_m=_energy_per_metre(table, walked, actuator_specs(plant["actuators"])),
                   planned_margin_m=planned, **_walked(result), timing=timing)


def _walked(result, fast: bool = False) -> dict:
    """A walk's slide, turn and sole depth, recorded with every trial that walked to its end, and
    what grades one that failed its verdict (``Outcome.shortfall``).  The sole's depth only on the
    fast path, whose verdict it is (the plant's soft contact lets a sole in by its own amount, and
    the plant's verdict does not read it)."""
    return {"slip_m": result.max_slip_m, "tilt_rad": result.max_tilt_rad,
            "sole_m": result.min_sole_height_m if fast else float("nan")}


def _stage_of(result, stage: str) -> str:
    """``ideal`` for a candidate whose pattern fell in ideal tracking (the torque run, before any
    actuator: the plan's false stable), else ``stage``."""
    from ..filter.candidate import Status

    return "ideal" if result.status is Status.TRACKING_FAILED else stage


def _watched_trial(source: str, overrides: list[str], screen: str, timeout: float) -> Outcome:
    """``evaluate_trial`` in a watched child: an FMU crash or hang ends only this trial."""
    from .isolation import call_watched

    watched = call_watched(evaluate_trial, (source, overrides, screen), timeout)
    if watched.error is not None:
        return Outcome("plant", f"{type(watched.error).__name__}: {watched.error}".splitlines()[0], lasted_s=0.0)
    if watched.status is not None:  # (a crash or a hang counts as a fall at once)
        return Outcome("plant", f"{watched.status.value}: {watched.reason}", lasted_s=0.0)
    return watched.value


# ---------------------------------------------------------------- the study

def _quiet(optuna) -> None:
    """Optuna's own log lines and its experimental-feature warnings (the heartbeat, the metric
    names) stay out of the command's output; a trial's failure is in trials.csv."""
    import warnings

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


HEARTBEAT = 2.0  # s: a running trial's worker writes this often; silent for three, the trial is failed


def storage_url(out: Path) -> str:
    return f"sqlite:///{(Path(out) / 'study.db').resolve()}"


def _storage(out: Path):
    import optuna

    # the heartbeat lets a later run mark the trial of a worker killed outright as failed
    return optuna.storages.RDBStorage(storage_url(out), heartbeat_interval=HEARTBEAT, grace_period=3 * HEARTBEAT)


STARTUP_PER_KEY = 2  # TPE's random trials per key of the space, where design.startup_trials is unset


def startup_trials(design_section: dict, dims: list) -> int:
    """TPE's random start: ``design.startup_trials``, or twice the space's keys where it is unset
    (benchmarks/design_vs_grid.py: on two keys, 4 random trials reach the grid's best in fewer
    co-simulations than Optuna's default 10; on the default space's six, 12 is about that 10)."""
    given = design_section.get("startup_trials")
    return int(given) if given is not None else STARTUP_PER_KEY * len(dims)


def _sampler(name: str, seed: int | None, startup: int | None = None):
    import optuna

    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    # startup: the random trials before TPE models the study (None: Optuna's own default)
    extra = {} if startup is None else {"n_startup_trials": int(startup)}
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, **extra)


def _objectives(energy: bool) -> list[str]:
    return list(OBJECTIVES) if energy else list(OBJECTIVES[:2])


def _objective(source: str, dims: list[Dimension], screen: str, timeout: float, energy: bool, isolate: bool = True):
    def run(trial):
        values = {d.key: d.suggest(trial) for d in dims}
        try:
            over = overrides_of(dims, values)
            # (on a Dask worker, in its own process: Dask's own worker restarts stand for the watched child)
            outcome = _watched_trial(source, over, screen, timeout) if isolate else evaluate_trial(source, over, screen)
        except Exception as exc:  # noqa: BLE001  (recorded as the trial's reason; the study goes on)
            outcome = Outcome("invalid", f"{type(exc).__name__}: {exc}".splitlines()[0])
        for attr in ("stage", "reason", "speed_m_s", "margin_m", "energy_J_per_m", "planned_margin_m", "lasted_s",
                     "slip_m", "tilt_rad", "sole_m", "timing"):
            trial.set_user_attr(attr, getattr(outcome, attr))
        # Optuna's constraint (<= 0: feasible): how many stages short of a walk it stopped
        trial.set_constraint("walks", outcome.violation())
        objs = {"speed_m_s": outcome.speed_m_s, "margin_m": outcome.margin_m, "energy_J_per_m": outcome.energy_J_per_m}
        bad = {"speed_m_s": 0.0, "margin_m": -1.0, "energy_J_per_m": 1e9}  # an infeasible trial's stand-ins
        return tuple(objs[k] if math.isfinite(objs[k]) else bad[k] for k in _objectives(energy))
    return run


def _worker(out: str, study_name: str, source: str, dims, screen, timeout, energy, share, seed, wall) -> None:
    """A local worker process: its share of the trials, each in a watched child."""
    import optuna

    from .isolation import worker_start

    worker_start()
    _quiet(optuna)
    study = optuna.load_study(study_name=study_name, storage=_storage(Path(out)), sampler=_sampler(*seed))
    study.optimize(_objective(source, dims, screen, timeout, energy), n_trials=share, timeout=wall)


def _dask_worker(storage, study_name: str, source: str, dims, screen, timeout, energy, share, seed, wall) -> int:
    """A Dask task: its share of the trials through the study's DaskStorage (the scheduler holds
    the SQLite storage), each evaluated in the Dask worker's own process; its sampler its own seed."""
    import optuna

    _quiet(optuna)
    study = optuna.load_study(study_name=study_name, storage=storage, sampler=_sampler(*seed))
    study.optimize(_objective(source, dims, screen, timeout, energy, isolate=False), n_trials=share, timeout=wall)
    return share


@dataclass(frozen=True)
class DesignRun:
    study_name: str
    trials: "object"   # DataFrame: every trial
    pareto: "object"   # DataFrame: the feasible trials no other beats on every objective
    objectives: list


def design(scenario: Scenario, out: Path, *, trials: int | None = None, timeout: float | None = None,
           workers: int | None = None, resume: bool = False, progress: bool = True, executor: str = "process",
           scheduler: str | None = None) -> DesignRun:
    """Run (or, with ``resume``, continue) the study in ``out`` and write its outputs there.

    ``executor``: ``process`` (``workers`` local processes sharing ``out/study.db``) or ``dask``
    (``workers`` tasks on the Dask cluster at ``scheduler``, sharing the study through Optuna's
    ``DaskStorage``, which keeps the same ``out/study.db`` open on the scheduler's machine)."""
    import importlib.util

    from .isolation import candidate_timeout
    from .sweep import check_executor

    if importlib.util.find_spec("optuna") is None:  # (before importing it: the one line says how to get it)
        raise DesignError("cosim design needs Optuna: pip install -e '.[design]'")
    if executor not in ("process", "dask"):
        raise DesignError(f"--executor {executor}: cosim design runs on process or dask")
    if executor == "dask":
        check_executor(executor, None, scheduler)
        if importlib.util.find_spec("optuna_integration") is None:
            raise DesignError("cosim design --executor dask needs optuna-integration: pip install -e '.[design]'")
    out = Path(out)
    dims = search_space(scenario)
    d = scenario["design"]
    startup = startup_trials(d, dims)
    trials = trials or d["trials"]
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise DesignError(f"--workers {workers}: must be at least 1")
    db = out / "study.db"
    if db.exists() and not resume:
        raise DesignError(f"{out} already holds a study (study.db): add --resume to continue it, or choose another --out")
    if resume and not db.exists():
        raise DesignError(f"--resume: {out} holds no study to continue (no study.db)")
    from ..actuation.spec import actuator_specs

    energy = reports_power(actuator_specs(scenario["actuators"]))
    names = _objectives(energy)
    import optuna

    out.mkdir(parents=True, exist_ok=True)
    source = _base_scenario(scenario, out, resume)
    _quiet(optuna)
    name = f"{scenario['name']}-design"
    study = optuna.create_study(study_name=name, storage=_storage(out), load_if_exists=resume,
                                directions=[DIRECTIONS[k] for k in names],
                                sampler=_sampler(d["sampler"], d["seed"], startup))
    if resume and list(study.metric_names or names) != names:
        raise DesignError(f"--resume: the study in {out} has objectives {study.metric_names}, not {names}")
    study.set_metric_names(names)
    study.set_user_attr("source", str(source))
    if resume:
        _fail_unbeaten(study, out)
    done_before = len(study.trials)
    total = done_before + trials
    limit = timeout if timeout is not None else float(d["timeout"]) if d.get("timeout") else None
    per_trial = candidate_timeout(scenario.data) * 3  # the torque run, the plant and a margin
    args = (str(out), name, str(source), dims, d["screen"], per_trial, energy)
    workers = min(workers, trials)
    shares = [trials // workers + (1 if i < trials % workers else 0) for i in range(workers)]
    # each worker its own seed, and a resumed study new ones (the same seed would draw the same
    # startup trials again)
    seeds = [None if d["seed"] is None else d["seed"] + 7919 * done_before + i for i in range(workers)]
    if executor == "dask":
        _on_dask(scheduler, out, args[1:], shares, [(d["sampler"], seed, startup) for seed in seeds], limit, study,
                 done_before, total, progress)
    else:
        context = mp.get_context("fork")
        # not daemonic: each worker forks the watched child of its trial (worker_start makes it die
        # with this process all the same)
        procs = [context.Process(target=_worker, args=args + (shares[i], (d["sampler"], seeds[i], startup), limit))
                 for i in range(workers)]
        for p in procs:
            p.start()
        def stop():
            for p in procs:
                p.terminate()
                p.join()
        _watch(lambda: any(p.is_alive() for p in procs), stop, study, done_before, total, progress)
        for p in procs:
            p.join()
    return write_design_outputs(load(source), out, study, dims, names)


def _on_dask(scheduler: str, out: Path, args: tuple, shares: list[int], seeds: list, limit, study, done_before: int,
             total: int, progress: bool) -> None:
    """The workers as Dask tasks.  A Dask worker that dies mid-trial (an FMU crash) leaves its trial
    running in the storage, and Dask runs the task again elsewhere; once every task has ended no
    trial can still be running, so those left are failed."""
    import optuna
    from dask.distributed import Client
    from optuna_integration.dask import DaskStorage

    try:
        client = Client(scheduler, timeout=10)
    except OSError as exc:
        raise DesignError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        storage = DaskStorage(storage_url(out), client=client)
        futures = [client.submit(_dask_worker, storage, *args, share, seed, limit, pure=False)
                   for share, seed in zip(shares, seeds)]
        _watch(lambda: not all(f.done() for f in futures), lambda: client.cancel(futures), study, done_before, total,
               progress)
        failed = [f for f in futures if f.status == "error"]
        for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            study._storage.set_trial_state_values(trial._trial_id, state=optuna.trial.TrialState.FAIL)
        if failed:
            LOG.warning("%d of %d Dask tasks failed (%s); the study keeps every trial they finished", len(failed),
                        len(futures), failed[0].exception())
    finally:
        client.close()


def _fail_unbeaten(study, out: Path) -> None:
    """Fail the running trials that never wrote a heartbeat and started longer ago than the grace
    period: a worker killed before its trial's first heartbeat.  Optuna's stale-trial check passes
    over a trial without a heartbeat, so that trial would stay running for ever; a live worker
    writes its first within HEARTBEAT of starting it."""
    import datetime
    import sqlite3

    import optuna

    running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    if not running:
        return
    with sqlite3.connect(f"file:{Path(out) / 'study.db'}?mode=ro", uri=True) as db:
        beaten = {row[0] for row in db.execute("SELECT trial_id FROM trial_heartbeats")}
    now = datetime.datetime.now()
    for trial in running:
        started = trial.datetime_start
        if trial._trial_id not in beaten and started is not None and (now - started).total_seconds() > 3 * HEARTBEAT:
            try:
                study._storage.set_trial_state_values(trial._trial_id, state=optuna.trial.TrialState.FAIL)
            except optuna.exceptions.UpdateFinishedTrialError:  # another process finished it meanwhile
                pass


def _base_scenario(scenario: Scenario, out: Path, resume: bool) -> Path:
    """The study's own copy of its scenario (``DIR/scenario.yaml``, every FMU path absolute), which
    every trial loads with its values: the study does not depend on the file it came from, and a
    resumed study must be given the same scenario."""
    import yaml

    from ..outputs import files
    from .sweep import absolute_fmus

    path = out / "scenario.yaml"
    data = absolute_fmus(scenario.data)
    if resume:
        if not path.is_file() or load(path).data != data:
            raise DesignError(f"--resume: the study in {out} was made from another scenario (its scenario.yaml "
                              "differs); use a new --out")
        return path
    files.write_text(path, "# the scenario of this cosim design study (every trial loads it with its values)\n"
                     + yaml.safe_dump(data, sort_keys=False))
    return path


def _watch(running, stop, study, done_before: int, total: int, progress: bool) -> None:
    """Wait while ``running()`` with a progress bar showing the best feasible speed so far;
    ``stop()`` the workers on an interrupt."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done_before, desc="trials", unit="trial", disable=not progress, dynamic_ncols=True)
    try:
        while running():
            time.sleep(1.0)
            finished = [t for t in study.get_trials(deepcopy=False) if t.state.is_finished()]
            bar.n = len(finished)
            best = max((t.values[0] for t in finished if t.values and t.user_attrs.get("stage") == "feasible"), default=None)
            bar.set_postfix_str(f"best speed {best * 100:.2f} cm/s" if best is not None else "no feasible walk yet")
            bar.refresh()
    except BaseException:
        stop()
        raise
    finally:
        bar.close()


# ---------------------------------------------------------------- outputs

def _frames(study, dims: list[Dimension], names: list[str]):
    import pandas as pd

    rows = []
    for t in study.get_trials(deepcopy=False):
        row = {"number": t.number, "state": t.state.name.lower(), "stage": t.user_attrs.get("stage", ""),
               "reason": t.user_attrs.get("reason", "")}
        row.update({d.key: t.params.get(d.key) for d in dims})
        for k in names + ["planned_margin_m", "lasted_s"]:  # the outcome's own numbers, not the sampler's stand-ins
            value = t.user_attrs.get(k)
            row[k] = math.nan if value is None else value
        rows.append(row)
    trials = pd.DataFrame(rows)
    if trials.empty:
        return trials, trials
    ok = trials[trials.stage == "feasible"]
    names = [k for k in names if ok[k].notna().any()] or names  # (an objective no trial measured decides nothing)
    signs = np.array([1.0 if DIRECTIONS[k] == "maximize" else -1.0 for k in names])
    values = ok[names].to_numpy(float) * signs
    keep = [i for i in range(len(ok)) if not any(np.all(values[j] >= values[i]) and np.any(values[j] > values[i])
                                                  for j in range(len(ok)) if j != i)]
    return trials, ok.iloc[keep].sort_values("speed_m_s", ascending=False)


def write_design_outputs(scenario: Scenario, out: Path, study, dims: list[Dimension], names: list[str]) -> DesignRun:
    """trials.csv and pareto.csv (with their units sidecars), pareto.png and best/<trial>.yaml."""
    import yaml

    from ..outputs import files

    trials, pareto = _frames(study, dims, names)
    units = {}
    for d in dims:
        node = _key_schema(d.key) or {}
        units[d.key] = {"unit": node.get("x-unit", "1") if d.choices is None and d.scale is None else "1",
                        "description": f"the trial's value of {d.key}" + (f" (a fraction of {d.scale})" if d.scale else ""),
                        "source": "design"}
    files.write_csv(out / "trials.csv", trials, units)
    files.write_csv(out / "pareto.csv", pareto, units)
    best = out / "best"
    for _, row in pareto.iterrows():
        values = {d.key: row[d.key] for d in dims}
        chosen = load(scenario.source, overrides_of(dims, values))
        data = chosen.data
        data.pop("design", None)
        files.write_text(best / f"trial_{int(row['number'])}.yaml",
                         f"# cosim design: trial {int(row['number'])} of {out / 'study.db'}; `cosim simulate` "
                         "this file reproduces its walk\n" + yaml.safe_dump(data, sort_keys=False))
    files.write_figure(out / "pareto.png", _pareto_figure(trials, pareto, names, scenario["name"]))
    return DesignRun(study.study_name, trials, pareto, names)


def _pareto_figure(trials, pareto, names, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    if not trials.empty:
        walked = trials[trials.stage == "feasible"]
        floor = -30.0  # mm: a screened trial's planned margin can be metres off; drawn at the axis's foot
        shown = np.maximum(trials.margin_m.to_numpy(float) * 1000, floor)
        ax.scatter(trials.speed_m_s * 100, shown, s=10, color="0.75",
                   label=f"trials (screened or fallen; below {floor:g} mm drawn at {floor:g})")
        if len(walked):
            colour = walked["energy_J_per_m"] if "energy_J_per_m" in names and walked["energy_J_per_m"].notna().any() else None
            style = {"c": colour, "cmap": "viridis"} if colour is not None else {"color": "C0"}
            sc = ax.scatter(walked.speed_m_s * 100, walked.margin_m * 1000, s=24, label="walks (full co-simulation)",
                            **style)
            if colour is not None:
                fig.colorbar(sc, ax=ax, label="energy per metre (J/m)")
        if len(pareto):
            p = pareto.sort_values("speed_m_s")
            ax.plot(p.speed_m_s * 100, p.margin_m * 1000, "k--", lw=1, label="Pareto front")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xlabel("walking speed Ds / Tc (cm/s)")
    ax.set_ylabel("windowed ZMP margin (mm)")
    ax.set_title(f"{title}: cosim design")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig
