"""Issue 9's check that the restructuring changed no output: the commands' CSV files, recorded
by the code before the move (tests/data/before_move), are reproduced byte for byte.  This test
and its recorded files are removed once the move has landed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORDED = ROOT / "tests" / "data" / "before_move"
SMALL = ["--set", "filter.resolution=0.02", "--set", "gait.cycles=1.5", "--workers", "2"]


def cosim(*args):
    return subprocess.run([sys.executable, "-m", "cosim", *args], cwd=ROOT, capture_output=True, text=True)


@pytest.mark.parametrize("name", ["paper", "paper_lag", "paper_dc", "child_size"])
def test_cosim_run_surface_is_unchanged(name, tmp_path):
    cosim("run", f"scenarios/{name}.yaml", "--out", str(tmp_path / "run"), "--quiet", *SMALL)
    for recorded in (RECORDED / f"run_{name}").iterdir():
        produced = tmp_path / "run" / (recorded.name if recorded.name == "surface.csv" else f"best/{recorded.name}")
        assert produced.read_bytes() == recorded.read_bytes(), recorded


def test_cosim_simulate_and_pattern_are_unchanged(tmp_path):
    cosim("simulate", "scenarios/paper.yaml", "--out", str(tmp_path / "sim"), "--set", "plant.gif=false",
          "--set", "gait.cycles=1")
    cosim("pattern", "scenarios/paper.yaml", "--set", "gait.cycles=1", "--out", str(tmp_path / "pat"))
    for folder in ("sim_paper", "pat_paper"):
        for recorded in (RECORDED / folder).iterdir():
            produced = tmp_path / folder.split("_")[0] / recorded.name
            assert produced.read_bytes() == recorded.read_bytes(), recorded
