"""Candidates in worker processes that the parent watches, so that FMU code cannot take the
sweep down with it (libcosim's proxy-fmu runs each FMU out of process; here the grain is the
candidate, whose FMUs all run in one worker).

Each worker evaluates one candidate at a time and sends its result back over a pipe.  The parent
waits on the pipes, the workers' process sentinels and the earliest deadline at once:

* a result: passed on, and the worker gets the next candidate;
* a worker that dies (``abort()``, a segfault in an FMU, the OOM killer): that candidate is
  recorded as ``fmu_crash`` with the signal and the worker's last FMU call (the ``Trail`` it kept
  in shared memory), and a new worker takes its place;
* a candidate that outlives its deadline (an FMU whose doStep never returns): the worker is
  killed, the candidate recorded as ``fmu_timeout`` the same way, and a new worker started.

Workers die with their parent (Linux's PR_SET_PDEATHSIG) and ignore Ctrl-C, which is the
parent's to handle.
"""

from __future__ import annotations

import multiprocessing as mp
import shutil
import signal
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Iterator

from ..errors import UserError
from .candidate import CandidateResult, Status, evaluate_candidate

Candidates = list[tuple[float, float]]


def candidate_timeout(data: dict) -> float:
    """The scenario's ``filter.candidate_timeout``, or the default from the candidate's expected
    cost: 60 s plus 2 s per simulated second (the walk and the 2 s warm-up).  Measured on the
    2-core machine a candidate takes about 0.1 s in the fast path and 1.3 s of CPU in the plant
    mode for the paper's 9.5 s, so the default leaves a margin of 10 to 100 times."""
    f = data["filter"]
    if f.get("candidate_timeout"):
        return float(f["candidate_timeout"])
    from ..model.pattern import walk_duration

    simulated = walk_duration(data["gait"]) + 2.0
    return 60.0 + 2.0 * simulated


@contextmanager
def _temp_root():
    """One temporary folder for everything the children make (unzipped FMUs, URDFs, work
    folders), removed by this process however they end: a killed child cleans up nothing."""
    root = tempfile.mkdtemp(prefix="cosim-run-")
    try:
        yield root
    finally:
        shutil.rmtree(root, ignore_errors=True)


def worker_start(temp_root: str | None = None) -> None:
    """A worker's start (watched or a plain pool's): Ctrl-C is the parent's to handle, SIGTERM
    ends it, and it dies with its parent (Linux's PR_SET_PDEATHSIG), so a killed sweep leaves no
    worker behind; ``temp_root``: where its temporary files go."""
    if temp_root:
        tempfile.tempdir = temp_root  # this child's temporary files go under the parent's root
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's handler is the parent's
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the parent's terminate() still ends them
        pass


def _worker(conn, trail, temp_root) -> None:
    from ..fmi.instance import record_calls_in

    worker_start(temp_root)
    record_calls_in(trail)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        data, source, xed, xsd, keep_detail = task
        trail.clear()
        try:
            conn.send(evaluate_candidate(data, source, xed, xsd, keep_detail))
        except UserError as exc:  # the scenario's mistake: the parent stops the sweep with its message
            conn.send(exc)


@dataclass
class _Slot:
    process: mp.Process
    conn: object
    trail: object
    task: tuple[float, float] | None = None
    deadline: float = field(default=float("inf"))


def _spawn(context, temp_root: str) -> _Slot:
    from ..fmi.instance import Trail

    trail = Trail()
    parent, child = context.Pipe()
    process = context.Process(target=_worker, args=(child, trail, temp_root), daemon=True)
    process.start()
    child.close()
    return _Slot(process=process, conn=parent, trail=trail)


def _signal_name(exitcode: int | None) -> str:
    if exitcode is None or exitcode >= 0:
        return f"exit code {exitcode}"
    try:
        return signal.Signals(-exitcode).name
    except ValueError:
        return f"signal {-exitcode}"


def _failed(task: tuple[float, float], status: Status, reason: str) -> CandidateResult:
    return CandidateResult(xed_m=float(task[0]), xsd_m=float(task[1]), status=status, reason=reason, timing={})


def watched_pool(workers: int, timeout: float | None = None):
    """An executor (the interface of ``sweep.executor_for``) over ``workers`` watched processes."""

    def run(data: dict, source: str, candidates: Candidates, keep_detail: bool) -> Iterator[CandidateResult]:
        limit = timeout if timeout is not None else candidate_timeout(data)
        context = mp.get_context("fork")
        queue = list(reversed(candidates))
        with _temp_root() as root:
            yield from _watch(context, root, queue, limit, workers, len(candidates), data, source, keep_detail)

    return run


def _watch(context, root: str, queue: list, limit: float, workers: int, total: int, data: dict, source: str,
           keep_detail: bool) -> Iterator[CandidateResult]:
    """The parent's loop over the watched workers (see the module's docstring)."""
    slots = [_spawn(context, root) for _ in range(max(1, min(workers, total)))]

    def assign(slot: _Slot) -> None:
        if queue:
            slot.task = queue.pop()
            slot.deadline = time.monotonic() + limit
            slot.conn.send((data, source, slot.task[0], slot.task[1], keep_detail))
        else:
            slot.task, slot.deadline = None, float("inf")

    def replace(slot: _Slot) -> _Slot:
        slot.conn.close()
        fresh = _spawn(context, root)
        slots[slots.index(slot)] = fresh
        assign(fresh)
        return fresh

    try:
        for slot in slots:
            assign(slot)
        while any(s.task is not None for s in slots):
            busy = [s for s in slots if s.task is not None]
            wake = min(s.deadline for s in busy) - time.monotonic()
            ready = set(wait([s.conn for s in busy] + [s.process.sentinel for s in busy], timeout=max(wake, 0)))
            for slot in busy:
                if slot.conn in ready:
                    try:
                        result = slot.conn.recv()
                    except (EOFError, OSError):
                        result = None  # it died while answering: the sentinel says how
                    if isinstance(result, UserError):
                        raise result  # as a pool's worker would (evaluate_candidate re-raises it)
                    if result is not None:
                        assign(slot)
                        yield result
                        continue
                if slot.process.sentinel in ready or not slot.process.is_alive():
                    slot.process.join()
                    task = slot.task
                    yield _failed(task, Status.FMU_CRASH,
                                  f"the candidate's worker died ({_signal_name(slot.process.exitcode)}) in "
                                  f"{slot.trail.describe()}")
                    replace(slot)
                elif time.monotonic() >= slot.deadline:
                    task, where = slot.task, slot.trail.describe()
                    slot.process.kill()
                    slot.process.join()
                    yield _failed(task, Status.FMU_TIMEOUT,
                                  f"no result after {limit:g} s (filter.candidate_timeout) in {where}")
                    replace(slot)
    finally:
        for slot in slots:
            try:
                slot.conn.send(None)
            except (OSError, ValueError):
                pass
        for slot in slots:
            slot.process.join(timeout=1.0)
            if slot.process.is_alive():
                slot.process.kill()
                slot.process.join()
            slot.conn.close()


# ---------------------------------------------------------------- one watched call

@dataclass(frozen=True)
class Watched:
    """What became of a call run in a watched child process: its value, or how it ended."""

    value: object = None
    status: Status | None = None  # None: the call returned (or raised: ``error``)
    reason: str = ""
    error: BaseException | None = None


def _call_child(conn, trail, target, args, temp_root) -> None:
    from ..fmi.instance import record_calls_in

    worker_start(temp_root)
    record_calls_in(trail)
    try:
        conn.send(("value", target(*args)))
    except BaseException as exc:  # noqa: BLE001  (handed to the parent, which raises it)
        try:
            conn.send(("error", exc))
        except Exception:  # noqa: BLE001  (an exception that does not pickle)
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))


def call_watched(target, args: tuple, timeout: float) -> Watched:
    """``target(*args)`` in a forked child that this process watches: a crash of FMU code in it
    gives status fmu_crash, a call that outlives ``timeout`` fmu_timeout (the child is killed),
    each with the child's last FMU call."""
    from ..fmi.instance import Trail

    with _temp_root() as root:
        return _call(target, args, timeout, Trail(), root)


def _call(target, args: tuple, timeout: float, trail, root: str) -> Watched:
    context = mp.get_context("fork")
    parent, child = context.Pipe()
    process = context.Process(target=_call_child, args=(child, trail, target, args, root), daemon=True)
    process.start()
    child.close()
    try:
        ready = wait([parent, process.sentinel], timeout=timeout)
        if parent in ready:
            try:
                kind, value = parent.recv()
            except (EOFError, OSError):
                kind, value = None, None
            if kind == "value":
                return Watched(value=value)
            if kind == "error":
                return Watched(error=value)
        if ready:
            process.join()
            return Watched(status=Status.FMU_CRASH,
                           reason=f"the process died ({_signal_name(process.exitcode)}) in {trail.describe()}")
        where = trail.describe()
        process.kill()
        return Watched(status=Status.FMU_TIMEOUT, reason=f"no result after {timeout:g} s in {where}")
    finally:
        if process.is_alive():
            process.kill()
        process.join()
        parent.close()
