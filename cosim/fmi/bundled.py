"""The FMUs this project builds from modelica/ (fmus/, FMI 2.0; fmus/fmi3/, FMI 3.0)."""

from __future__ import annotations

from pathlib import Path

FMU_DIR = Path(__file__).resolve().parents[2] / "fmus"


def bundled_fmu(name: str) -> Path:
    """The path of one of the project's own FMUs, e.g. ``bundled_fmu("SMAJointStandalone.fmu")``."""
    return FMU_DIR / name
