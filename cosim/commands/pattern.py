"""``cosim pattern``: one walking pattern, its ZMP margin and its files."""

from __future__ import annotations

from pathlib import Path

from ..model.setup import requested_pattern
from ..outputs.pattern import write_pattern_outputs
from ..scenario import Scenario


def run_pattern(scenario: Scenario, out: Path, xed: float | None = None, xsd: float | None = None) -> dict:
    s, pattern, xed, xsd = requested_pattern(scenario, xed, xsd)
    return write_pattern_outputs(out, s, pattern, xed, xsd)
