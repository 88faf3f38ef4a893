"""Evaluating many candidates: one interface over three executors (in this process, local worker
processes watched by this one, a Dask cluster), each yielding results as they finish.

``cosim run`` uses the watched workers (``isolation.py``) whatever their number: FMU code that
crashes or hangs ends its candidate, not the sweep.  ``serial`` (in this process, no isolation)
and the plain process pool remain for comparison: ``benchmarks/bench_filter.py`` measures what
the isolation costs against them."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Callable, Iterator

from ..errors import UserError
from ..scenario import Scenario
from .candidate import CandidateResult, evaluate_candidate

Candidates = list[tuple[float, float]]


def serial(data: dict, source: str, candidates: Candidates, keep_detail: bool) -> Iterator[CandidateResult]:
    for a, b in candidates:
        yield evaluate_candidate(data, source, a, b, keep_detail)


def process_pool(workers: int):
    def run(data: dict, source: str, candidates: Candidates, keep_detail: bool) -> Iterator[CandidateResult]:
        from .isolation import worker_start

        pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_start)
        try:
            pending = {pool.submit(evaluate_candidate, data, source, a, b, keep_detail) for a, b in candidates}
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
    return run


def check_executor(executor: str = "process", workers: int | None = None, scheduler: str | None = None) -> None:
    """Refuse an executor that cannot run, before a sweep writes anything (its journal, the lock)."""
    if workers is not None and workers < 1:
        raise UserError(f"--workers {workers}: must be at least 1 (default: all cores)")
    if executor == "dask":
        try:
            found = importlib.util.find_spec("dask.distributed") is not None
        except ImportError:  # (no dask at all)
            found = False
        if not found:
            raise UserError("--executor dask needs dask[distributed]: pip install -e '.[dask]'")
        if not scheduler:
            raise UserError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")


def dask_cluster(scheduler: str | None):
    """A Dask cluster's executor (``executor_for`` has checked that dask is there and the scheduler given)."""
    from dask.distributed import Client, as_completed

    def run(data: dict, source: str, candidates: Candidates, keep_detail: bool) -> Iterator[CandidateResult]:
        try:
            client = Client(scheduler, timeout=10)
        except OSError as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            futures = [client.submit(evaluate_candidate, data, source, a, b, keep_detail, pure=False)
                       for a, b in candidates]
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.close()
    return run


def executor_for(executor: str = "process", workers: int | None = None, scheduler: str | None = None):
    """``process``: watched workers (isolated); ``pool``: a plain process pool (a crashing FMU
    breaks it); ``serial``: this process; ``dask``: a Dask cluster."""
    from .isolation import watched_pool

    check_executor(executor, workers, scheduler)
    if executor == "dask":
        return dask_cluster(scheduler)
    workers = workers or os.cpu_count() or 1
    if executor == "serial":
        return serial
    if executor == "pool":
        return process_pool(workers)
    return watched_pool(workers)


def absolute_fmus(data: dict) -> dict:
    """The scenario with every FMU path absolute, so that any worker finds the same FMUs."""
    data = json.loads(json.dumps(data))
    for entry in data.get("actuators", {}).values():
        for key in ("fmu", "standalone_fmu"):
            if entry.get(key):
                entry[key] = str(Path(entry[key]).resolve())
    return data


def sweep(scenario: Scenario, candidates: Candidates, *, executor: str = "process", workers: int | None = None,
          scheduler: str | None = None, on_result: Callable[[CandidateResult], None] | None = None,
          progress: bool = True, done_before: int = 0, total: int | None = None,
          keep_detail: bool = False) -> list[CandidateResult]:
    """Evaluate the candidates in parallel; ``on_result`` sees each result as it finishes."""
    from tqdm import tqdm

    run = executor_for(executor, workers, scheduler)
    results = []
    bar = tqdm(total=total or len(candidates), initial=done_before, desc="candidates", unit="cand", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)
    try:
        if candidates:
            for result in run(absolute_fmus(scenario.data), scenario.source, candidates, keep_detail):
                results.append(result)
                if on_result:
                    on_result(result)
                bar.update(1)
    finally:
        bar.close()
    return results
