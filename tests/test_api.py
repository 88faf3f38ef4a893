"""The Python interface, called the way the documentation's "From Python" example (docs/usage.md) calls it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import cosim
from cosim.errors import UserError

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_example(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # from anywhere: the shipped scenario by name, its FMUs bundled
    s = cosim.load_scenario("flat", {"gait.cycles": 2})
    assert s["gait"]["cycles"] == 2 and Path(s["actuators"]["knee_r"]["fmu"]).is_file()
    plan = cosim.pattern(s)
    assert isinstance(plan, pd.DataFrame) and plan["time"].iloc[-1] == pytest.approx(2 * 6.0 + 1.2 + 6.0)  # from rest
    sim = cosim.simulate(s, overrides={"plant.mode": "ideal"})
    assert not sim.fallen and sim.summary["status"] == "ok" and sim.summary["stable"]
    assert {"time", "base_x", "margin", "zmp_x"} <= set(sim.trace.columns)
    planned = plan["hip_x"].iloc[-1] - plan["hip_x"].iloc[0]
    assert sim.trace["base_x"].iloc[-1] - sim.trace["base_x"].iloc[0] == pytest.approx(planned, abs=0.01)
    result = cosim.run_filter("flat", ["filter.resolution=0.03"], workers=2)
    assert result.verdict == "too_fast" and result.best is None and len(result.surface) == 4
    assert list(tmp_path.iterdir()) == []  # nothing written unless asked


def test_the_api_gives_what_the_commands_write(tmp_path):
    s = cosim.load_scenario(ROOT / "scenarios" / "paper.yaml", ["gait.cycle_time=6"])
    plan = cosim.pattern(s, out=tmp_path / "pattern")
    written = pd.read_csv(tmp_path / "pattern" / "trace.csv")
    assert list(written.columns) == list(plan.columns)
    np.testing.assert_allclose(written.to_numpy(), plan.to_numpy(), rtol=1e-9, atol=1e-12)
    quick = {"filter.resolution": 0.03}
    in_memory = cosim.run_filter(s, quick, workers=2)
    on_disk = cosim.run_filter(s, quick, workers=2, out=tmp_path / "run")
    pd.testing.assert_frame_equal(in_memory.surface, on_disk.surface)
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["verdict"] == on_disk.verdict


def test_a_dict_scenario_and_its_errors():
    data = {"robot": {"height": 0.4, "mass": 1.0}, "gait": {"cycle_time": 3.0, "step_length": 0.12}}
    s = cosim.load_scenario(data)
    assert s["robot"]["height"] == 0.4 and s["control"]["xed"] is None
    with pytest.raises(UserError, match=r"gait: missing required key"):
        cosim.load_scenario({"robot": {"height": 0.4, "mass": 1.0}})
    with pytest.raises(UserError, match=r"^override gait.cycle_time: "):  # a key, not the CLI's flag
        cosim.load_scenario(data, {"gait.cycle_time": -1.0})


def test_out_is_claimed_as_the_commands_claim_it(tmp_path):
    """``out=`` refuses a file and the filesystem root as ``--out`` does (before, the API's
    run_filter raised FileExistsError on a file), and bad input leaves no folder behind."""
    a_file = tmp_path / "f.txt"
    a_file.write_text("keep")
    for out in (a_file, Path("/")):
        with pytest.raises(UserError, match="--out"):
            cosim.pattern("paper", out=out)
        with pytest.raises(UserError, match="--out"):
            cosim.run_filter("paper", ["filter.resolution=0.04"], out=out)
    assert a_file.read_text() == "keep"
    with pytest.raises(UserError, match="--xed"):
        cosim.pattern("paper", xed=0.5, out=tmp_path / "new")
    assert not (tmp_path / "new").exists()
    cosim.pattern("paper", out=tmp_path / "made")
    assert (tmp_path / "made" / "trace.csv").stat().st_size > 0
