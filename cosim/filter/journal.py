"""The sweep's journal (candidates.jsonl: one line per finished candidate, fsynced) and its
identity (sweep.json), so that an interrupted sweep resumes and computes only what is missing."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ..errors import UserError
from ..outputs import files
from ..scenario import Scenario
from .candidate import CandidateResult


class Journal:
    def __init__(self, path: Path):
        self.path = path

    def read(self) -> dict[str, CandidateResult]:
        results = {}
        if self.path.is_file():
            for line in self.path.read_text().splitlines():
                try:
                    result = CandidateResult.from_row(json.loads(line))
                except (json.JSONDecodeError, KeyError, TypeError, ValueError):  # a line torn by a kill: redone
                    continue
                results[result.key] = result
        return results

    def append(self, result: CandidateResult) -> None:
        line = dict(result.row(), timing=result.timing)
        torn = False
        if self.path.is_file() and self.path.stat().st_size:
            with open(self.path, "rb") as f:  # only the last byte: the journal can be long
                f.seek(-1, os.SEEK_END)
                torn = f.read(1) != b"\n"
        with open(self.path, "a") as f:
            # after a kill mid-line, the next line starts on a line of its own
            f.write(("\n" if torn else "") + json.dumps(files.jsonable(line)) + "\n")
            f.flush()
            os.fsync(f.fileno())


def scenario_digest(scenario: Scenario) -> str:
    return hashlib.sha256(json.dumps(scenario.data, sort_keys=True).encode()).hexdigest()


def open_sweep(out: Path, scenario: Scenario, grid: list[float], resume: bool,
               fmus: dict[str, str] | None = None) -> Journal:
    """The journal of the sweep in ``out``: a new one, or (``resume``) the one the same scenario,
    grid and FMU files (``fmus``: path -> SHA-256) left there.  A folder holding a sweep is never
    overwritten without ``resume``."""
    journal = Journal(out / "candidates.jsonl")
    identity = {"scenario_sha256": scenario_digest(scenario), "grid_m": grid, "source": scenario.source,
                "fmus_sha256": fmus or {}}
    marker = out / "sweep.json"
    if resume:
        if not marker.is_file():
            raise UserError(f"--resume: {out} holds no sweep to resume (no sweep.json)")
        recorded = json.loads(marker.read_text())
        if recorded.get("scenario_sha256") != identity["scenario_sha256"] or recorded.get("grid_m") != identity["grid_m"]:
            raise UserError(f"--resume: the sweep in {out} was made from another scenario or grid; use a new --out")
        changed = sorted(k for k in set(identity["fmus_sha256"]) | set(recorded.get("fmus_sha256", {}))
                         if identity["fmus_sha256"].get(k) != recorded.get("fmus_sha256", {}).get(k))
        if changed:
            raise UserError(f"--resume: {changed[0]} has changed since the sweep in {out} began (its results would "
                            "mix two FMUs); use a new --out")
    elif journal.path.exists() or marker.exists():
        raise UserError(f"{out} already holds a sweep: add --resume to finish it, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    files.write_json(marker, identity)
    return journal
