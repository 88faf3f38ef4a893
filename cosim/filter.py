"""The walking-pattern filter (the paper's Fig 5): ``cosim run`` and ``cosim speed-limit``.

For each (xed, xsd) of the grid, ``evaluate_candidate`` (a pure function of the scenario and
the candidate, so that any worker of any executor computes the same row):
1. the pattern and its ZMP margin; an unreachable or unstable pattern stops here;
2. the torques the pattern needs, from the plant's ideal-tracking mode;
3. the sizing of each SMA actuator (Eq 18, 19, 14, 17);
4. the real joint trajectories through the sized actuators (standalone, or the full plant);
5. the ZMP margin of the real motion.
The sweep keeps the candidate with the largest real margin.  Every finished candidate is
appended to ``candidates.jsonl`` and flushed to disk as it arrives, so an interrupted sweep
resumes with ``--resume`` and computes only what is missing.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures, outputs
from .errors import UserError
from .instance import FmuRunError
from .kinematics import UnreachableError
from .plant.biped import JOINTS
from .fmu import open_fmu
from .master import build_actuators
from .real import joint_trajectory, real_motion_from_joints, standalone_fmu_for
from .scenario import Scenario, validate
from .simulate import (WARMUP, joint_load_inertia, pattern_torques, real_motion, run_up, simulate_pattern,
                       size_actuators, sized_parameters, sma_joints, steps_per_sample)
from .sizing import SizingError, eq17_response_time, sustained_torque
from .study import pattern_of, setup, write_pattern_outputs
from .trajectory import PatternError
from .zmp import second_derivative

TOO_FAST_EXIT = 3
STATUSES = ("stable", "unstable_real", "unstable_pattern", "unreachable", "tracking_failed", "sizing_failed",
            "fallen", "fmu_error", "error")


class TooFast(UserError):
    exit_code = TOO_FAST_EXIT


def grid_values(step_length: float, resolution: float) -> np.ndarray:
    """0 to Ds/2 in steps of the resolution (the last point is Ds/2 itself when it falls on the grid)."""
    n = int(math.floor(step_length / 2 / resolution + 1e-9))
    return np.round(np.arange(n + 1) * resolution, 9)


# ---------------------------------------------------------------- one candidate

_SETUPS: dict[str, object] = {}


def _setup_for(data: dict, source: str):
    key = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
    if key not in _SETUPS:
        _SETUPS.clear()
        _SETUPS[key] = setup(Scenario(data=data, source=source))
    return _SETUPS[key]


def margin_after_settling(time: np.ndarray, margin: np.ndarray, start: float) -> float:
    keep = (time >= start) & np.isfinite(margin)
    return float(np.min(margin[keep])) if keep.any() else float("nan")


def evaluate_candidate(data: dict, source: str, xed: float, xsd: float, details: bool = False) -> dict:
    """One row of the surface (and, with ``details``, what the best candidate's folder needs).
    Whatever goes wrong in one candidate is recorded in its row; the sweep goes on."""
    try:
        return _evaluate(data, source, xed, xsd, details)
    except UserError:  # the scenario's own mistakes stop the sweep with their one-line message
        raise
    except Exception as exc:  # noqa: BLE001  (an FMU or a library failing in a way not foreseen)
        row = {"xed_m": float(xed), "xsd_m": float(xsd), "status": "error",
               "reason": f"{type(exc).__name__}: {exc}".splitlines()[0],
               "margin_planned_m": float("nan"), "margin_real_m": float("nan"), "timing": {}}
        for j in JOINTS:
            row[f"max_torque_{j}_Nm"] = row[f"response_time_{j}_s"] = float("nan")
        return row


def _evaluate(data: dict, source: str, xed: float, xsd: float, details: bool) -> dict:
    s = _setup_for(data, source)
    row: dict = {"xed_m": float(xed), "xsd_m": float(xsd), "status": "", "reason": "",
                 "margin_planned_m": float("nan"), "margin_real_m": float("nan")}
    for j in JOINTS:
        row[f"max_torque_{j}_Nm"] = float("nan")
        row[f"response_time_{j}_s"] = float("nan")
    timing = {"pattern_s": 0.0, "torques_s": 0.0, "sizing_s": 0.0, "actuators_s": 0.0}
    extra: dict = {}
    start = time.perf_counter()

    def done(status: str, reason: str = "") -> dict:
        row["status"], row["reason"] = status, reason
        row["timing"] = timing
        if details:
            row["details"] = extra
        return row

    try:
        pattern = pattern_of(s, xed, xsd)
    except (UnreachableError, PatternError) as exc:
        timing["pattern_s"] = time.perf_counter() - start
        return done("unreachable", str(exc))
    extra["pattern"] = pattern
    row["margin_planned_m"] = pattern.min_margin()[0]  # as `cosim pattern` reports it
    timing["pattern_s"] = time.perf_counter() - start
    if not row["margin_planned_m"] > 0:
        return done("unstable_pattern", "the planned ZMP leaves the support polygon")

    # 2. torques of the pattern: ideal tracking
    start = time.perf_counter()
    f = s.scenario["filter"]
    h = f["torque_time_step"]
    result, table = pattern_torques(s, pattern)
    timing["torques_s"] = time.perf_counter() - start
    if not result.completed:
        return done("tracking_failed", f"ideal tracking: {result.status} at t = {result.time:.3f} s")
    for j in JOINTS:
        row[f"max_torque_{j}_Nm"] = float(np.max(np.abs(table[f"tau_{j}"][int(run_up(s.gait) / h):])))
    extra["torque_table"] = table

    # 3. sizing
    start = time.perf_counter()
    try:
        joints = sma_joints(s.scenario["actuators"]) if s.scenario["actuation"]["sizing"] == "auto" else {}
        sizing = size_actuators(s, table, joints)
    except SizingError as exc:
        timing["sizing_s"] = time.perf_counter() - start
        return done("sizing_failed", str(exc))
    parameters = sized_parameters(sizing, joints, s.scenario["actuation"]["pulley_radius"])
    for j, js in sizing.items():
        row[f"response_time_{j}_s"] = js.response_time
    for j in JOINTS:
        if j not in sizing and "d" in parameters.get(j, {}):
            row[f"response_time_{j}_s"] = eq17_response_time(parameters[j]["d"])
    extra["sizing"] = sizing
    timing["sizing_s"] = time.perf_counter() - start

    # 4-5. the real trajectory and its margin
    start = time.perf_counter()
    try:
        if f["real_trajectory"] == "plant":
            with tempfile.TemporaryDirectory(prefix="cosim-cand-") as tmp:
                plant = s.scenario["plant"]
                run = simulate_pattern(s, pattern, mode="fmu", time_step=plant["time_step"],
                                       output_every=steps_per_sample(plant["output_rate"], plant["time_step"]),
                                       work=Path(tmp), parameters=parameters, warmup=WARMUP)
            timing["actuators_s"] = time.perf_counter() - start
            extra["run"] = run
            if not run.result.completed:
                status = "fmu_error" if run.result.status.startswith("fmu error") else "fallen"
                return done(status, f"{run.result.status} at t = {run.result.time:.3f} s")
            motion = real_motion(s.body, run.table)
            row["margin_real_m"] = margin_after_settling(run.table["time"], motion["margin"], run_up(s.gait))
        else:
            inertia = joint_load_inertia(s.body)
            real = {}
            t_tau = table["time"]
            for i, j in enumerate(JOINTS):
                # Eq 12 against the load the sizing assumed (the sustained torque, contact spikes
                # averaged out), less the part I_e·θ̈_ref of it that Eq 12's own inertia term
                # carries: an actuator that delivers the pattern's torque then follows the pattern
                load = (np.interp(pattern.time, t_tau, sustained_torque(table[f"tau_{j}"], h, settle=0.0))
                        - inertia[j] * second_derivative(pattern.columns[j], float(pattern.time[1] - pattern.time[0])))
                real[j] = joint_trajectory(s.scenario["actuators"][j], parameters.get(j, {}), inertia[j], pattern.time,
                                           pattern.columns[j], load, f["standalone_step"], WARMUP)
            motion = real_motion_from_joints(s.body, s.gait, pattern, real, s.scenario["evaluation"]["support_polygon"])
            extra["real_joints"], extra["real_motion"] = real, motion
            row["margin_real_m"] = margin_after_settling(pattern.time, motion["margin"], run_up(s.gait))
    except FmuRunError as exc:
        timing["actuators_s"] = time.perf_counter() - start
        return done("fmu_error", str(exc))
    timing["actuators_s"] = time.perf_counter() - start
    if row["margin_real_m"] > 0:
        return done("stable")
    return done("unstable_real", "the real motion's ZMP leaves the support polygon")


# ---------------------------------------------------------------- the sweep

def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def _absolute_fmus(data: dict) -> dict:
    data = json.loads(json.dumps(data))
    for entry in data.get("actuators", {}).values():
        for key in ("fmu", "standalone_fmu"):
            if entry.get(key):
                entry[key] = str(Path(entry[key]).resolve())
    return data


def _key(xed: float, xsd: float) -> str:
    return f"{xed:.9f},{xsd:.9f}"


class Journal:
    """candidates.jsonl: one line per finished candidate, flushed and fsynced as it is written."""

    def __init__(self, path: Path):
        self.path = path

    def read(self) -> dict[str, dict]:
        rows = {}
        if self.path.is_file():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # a line torn by a kill: that candidate is redone
                    continue
                rows[_key(row["xed_m"], row["xsd_m"])] = row
        return rows

    def append(self, row: dict) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps(outputs._jsonable(row)) + "\n")
            f.flush()
            os.fsync(f.fileno())


def sweep(scenario: Scenario, candidates: list[tuple[float, float]], *, executor: str = "process",
          workers: int | None = None, scheduler: str | None = None, on_row=None, progress: bool = True,
          done_before: int = 0, total: int | None = None) -> list[dict]:
    """Evaluate the candidates in parallel; ``on_row`` sees each row as it finishes."""
    from tqdm import tqdm

    data = _absolute_fmus(scenario.data)
    rows = []
    bar = tqdm(total=total or len(candidates), initial=done_before, desc="candidates", unit="cand", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)

    def finished(row):
        rows.append(row)
        if on_row:
            on_row(row)
        bar.update(1)

    try:
        if not candidates:
            return rows
        if executor == "dask":
            try:
                from dask.distributed import Client, as_completed
            except ImportError:
                raise UserError("--executor dask needs dask[distributed]: pip install -e '.[dask]'") from None
            if not scheduler:
                raise UserError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
            try:
                client = Client(scheduler, timeout=10)
            except OSError as exc:
                raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
            try:
                futures = [client.submit(evaluate_candidate, data, scenario.source, a, b, pure=False)
                           for a, b in candidates]
                for future in as_completed(futures):
                    finished(future.result())
            finally:
                client.close()
        else:
            workers = workers or os.cpu_count() or 1
            if workers == 1:
                for a, b in candidates:
                    finished(evaluate_candidate(data, scenario.source, a, b))
            else:
                pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
                try:
                    pending = {pool.submit(evaluate_candidate, data, scenario.source, a, b) for a, b in candidates}
                    while pending:
                        done, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for future in done:
                            finished(future.result())
                except BaseException:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
                pool.shutdown()
    finally:
        bar.close()
    return rows


def check_actuators(scenario: Scenario) -> None:
    """Every actuator mapping and its standalone FMU, checked before any candidate runs."""
    for actuator in build_actuators(scenario["actuators"]):
        actuator.instance.close()
    for joint, entry in scenario["actuators"].items():
        path, standalone = standalone_fmu_for(entry)
        if standalone:
            interface = open_fmu(path)
            interface.variable("theta_ref", ("input",), f"standalone FMU of joint {joint}")
            interface.variable("tau_load", ("input",), f"standalone FMU of joint {joint}")
            interface.variable("theta", ("output",), f"standalone FMU of joint {joint}")


def _scenario_digest(scenario: Scenario) -> str:
    return hashlib.sha256(json.dumps(scenario.data, sort_keys=True).encode()).hexdigest()


SURFACE_COLUMNS = (["xed_m", "xsd_m", "status", "margin_planned_m", "margin_real_m"]
                   + [f"max_torque_{j}_Nm" for j in JOINTS] + [f"response_time_{j}_s" for j in JOINTS] + ["reason"])


def surface_table(rows: list[dict]) -> pd.DataFrame:
    frame = pd.DataFrame([{c: r[c] for c in SURFACE_COLUMNS} for r in rows], columns=SURFACE_COLUMNS)
    return frame.sort_values(["xed_m", "xsd_m"]).reset_index(drop=True)


def best_row(rows: list[dict]) -> dict | None:
    stable = [r for r in rows if r["status"] == "stable"]
    if not stable:
        return None
    # the largest real margin; ties go to the first on the grid (deterministic)
    return max(sorted(stable, key=lambda r: (r["xed_m"], r["xsd_m"])), key=lambda r: r["margin_real_m"])


def run_filter(scenario: Scenario, out: Path, *, executor: str = "process", workers: int | None = None,
               scheduler: str | None = None, resume: bool = False, progress: bool = True) -> dict:
    """The whole filter, with its outputs in ``out``; raises TooFast when nothing is stable."""
    out = Path(out)
    check_actuators(scenario)
    grid = grid_values(scenario["gait"]["step_length"], scenario["filter"]["resolution"])
    candidates = [(float(a), float(b)) for a in grid for b in grid]
    journal = Journal(out / "candidates.jsonl")
    identity = {"scenario_sha256": _scenario_digest(scenario), "grid_m": grid.tolist(), "source": scenario.source}
    marker = out / "sweep.json"
    if resume:
        if not marker.is_file():
            raise UserError(f"--resume: {out} holds no sweep to resume (no sweep.json)")
        recorded = json.loads(marker.read_text())
        if recorded.get("scenario_sha256") != identity["scenario_sha256"] or recorded.get("grid_m") != identity["grid_m"]:
            raise UserError(f"--resume: the sweep in {out} was made from another scenario or grid; use a new --out")
    elif journal.path.exists() or marker.exists():
        raise UserError(f"{out} already holds a sweep: add --resume to finish it, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    outputs.write_json(marker, identity)
    known = journal.read() if resume else {}
    todo = [c for c in candidates if _key(*c) not in known]
    rows = list(known.values())
    rows += sweep(scenario, todo, executor=executor, workers=workers, scheduler=scheduler, on_row=journal.append,
                  progress=progress, done_before=len(candidates) - len(todo), total=len(candidates))
    rows = [r for r in rows if _key(r["xed_m"], r["xsd_m"]) in {_key(*c) for c in candidates}]
    return write_filter_outputs(scenario, out, rows)


def write_filter_outputs(scenario: Scenario, out: Path, rows: list[dict]) -> dict:
    surface = surface_table(rows)
    outputs.write_csv(out / "surface.csv", surface)
    outputs.write_figure(out / "surface.png", figures.surface_figure(surface, scenario["name"]))
    best = best_row(rows)
    counts = {status: int((surface["status"] == status).sum()) for status in STATUSES}
    timing = {k: float(sum((r.get("timing") or {}).get(k, 0.0) for r in rows)) for k in
              ("pattern_s", "torques_s", "sizing_s", "actuators_s")}
    summary = {"scenario": scenario.data, "candidates": len(rows), "counts": counts, "cpu_time_s": timing,
               "verdict": "ok" if best else "too_fast", "best": None}
    if best is None:
        summary["message"] = (f"no stable pattern: the cycle time Tc = {scenario['gait']['cycle_time']:g} s is too "
                              "short for these actuators")
        outputs.write_json(out / "summary.json", summary)
        return summary
    data = _absolute_fmus(scenario.data)
    detail = evaluate_candidate(data, scenario.source, best["xed_m"], best["xsd_m"], details=True)
    s = _setup_for(data, scenario.source)  # the setup that evaluation just made (cached)
    sizing = detail["details"].get("sizing", {})
    if sizing:
        outputs.write_csv(out / "actuators.csv", pd.DataFrame([v.as_row() for v in sizing.values()]))
    summary["best"] = {k: best[k] for k in SURFACE_COLUMNS}
    summary["actuators"] = {j: v.as_row() for j, v in sizing.items()}
    _write_best(out / "best", s, detail, summary)
    outputs.write_json(out / "summary.json", summary)
    return summary


def _write_best(folder: Path, s, detail: dict, summary: dict) -> None:
    d = detail["details"]
    pattern = d["pattern"]
    xed, xsd = detail["xed_m"], detail["xsd_m"]
    title = f"{s.scenario['name']}: best xed = {xed * 100:.1f} cm, xsd = {xsd * 100:.1f} cm"
    folder.mkdir(parents=True, exist_ok=True)
    torques = d["torque_table"]
    if "real_motion" in d:
        real, motion = d["real_joints"], d["real_motion"]
        table = {"time": pattern.time}
        for j in JOINTS:
            table[f"{j}_ref"] = pattern.columns[j]
            table[j] = real[j]
            table[f"tau_{j}"] = np.interp(pattern.time, torques["time"], torques[f"tau_{j}"])
        for key in ("zmp_x", "support_min_x", "support_max_x", "margin", "hip_x", "hip_y"):
            table[key] = motion[key]
        outputs.write_csv(folder / "real.csv", pd.DataFrame(table))
        outputs.write_figure(folder / "joints.png", figures.angles_figure(table, JOINTS, title + " (real vs reference)"))
        outputs.write_figure(folder / "zmp_real.png", figures.zmp_figure(motion, title + " (real motion)"))
    elif "run" in d:
        outputs.write_csv(folder / "simulation.csv", pd.DataFrame(d["run"].table))
    outputs.write_figure(folder / "torques.png", figures.torques_figure(torques, JOINTS, title + " (ideal tracking)"))
    write_pattern_outputs(folder, s, pattern, xed, xsd, {"filter": summary["best"]})


# ---------------------------------------------------------------- speed limit

def with_cycle_time(scenario: Scenario, cycle_time: float) -> Scenario:
    data = json.loads(json.dumps(scenario.data))
    data["gait"]["cycle_time"] = float(cycle_time)
    return validate(data, scenario.source)


def any_stable(scenario: Scenario, **kw) -> tuple[bool, list[dict]]:
    grid = grid_values(scenario["gait"]["step_length"], scenario["filter"]["resolution"])
    rows = sweep(scenario, [(float(a), float(b)) for a in grid for b in grid], progress=False, **kw)
    return best_row(rows) is not None, rows


def speed_limit(scenario: Scenario, out: Path, **kw) -> dict:
    """Bisect the cycle time for the shortest one at which the filter still finds a stable pattern."""
    check_actuators(scenario)
    sl = scenario["filter"]["speed_limit"]
    lo, hi = sl["min_cycle_time"], sl["max_cycle_time"] or scenario["gait"]["cycle_time"]
    log = []
    ok_hi, _ = any_stable(with_cycle_time(scenario, hi), **kw)
    log.append({"cycle_time_s": hi, "stable": ok_hi})
    if not ok_hi:
        raise TooFast(f"no stable pattern even at the longest cycle time tried, Tc = {hi:g} s "
                      "(raise filter.speed_limit.max_cycle_time or change the actuators)")
    ok_lo, _ = any_stable(with_cycle_time(scenario, lo), **kw)
    log.append({"cycle_time_s": lo, "stable": ok_lo})
    if ok_lo:
        hi = lo
    while hi - lo > sl["tolerance"] and not ok_lo:
        mid = 0.5 * (lo + hi)
        ok, _ = any_stable(with_cycle_time(scenario, mid), **kw)
        log.append({"cycle_time_s": mid, "stable": ok})
        print(f"Tc = {mid:.3f} s: {'a stable pattern' if ok else 'no stable pattern'}", file=sys.stderr)
        if ok:
            hi = mid
        else:
            lo = mid
    limit = with_cycle_time(scenario, hi)
    summary = run_filter(limit, out, progress=False, **kw)
    summary["speed_limit"] = {"cycle_time_s": hi, "unstable_below_s": None if ok_lo else lo,
                              "tolerance_s": sl["tolerance"], "bisection": log}
    outputs.write_json(Path(out) / "summary.json", summary)
    return summary
