"""The command line: outputs of a good run, and one clear line for every class of bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from helpers import DELAY_IDEAL_SET, PAPERS_SET

from cosim.scenario import load, schema

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


def cosim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_pattern_run_writes_every_output(tmp_path):
    out = tmp_path / "run"
    r = cosim("pattern", PAPER, "--out", out)
    assert r.returncode == 0, r.stderr
    for name in ("trace.csv", "segments.csv", "summary.json", "trajectories.png", "zmp.png"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob(".*tmp"))
    trace = pd.read_csv(out / "trace.csv")
    assert trace.columns[0] == "time" and len(trace) == 12601  # from rest: 3 steps + 0.6 + 3 s at 1 kHz
    summary = json.loads((out / "summary.json").read_text())
    assert summary["min_margin_m"] == pytest.approx(trace["margin"].min(), abs=1e-9)
    assert set(summary["rms_from_scaled_human_m"]) == {"hip_x", "hip_y", "ankle_r_x", "ankle_r_y"}
    seg = pd.read_csv(out / "segments.csv")
    assert list(seg.columns[:4]) == ["segment", "mass_kg", "length_m", "inertia_kgm2"]
    assert seg.mass_kg.sum() == pytest.approx(1.0)


def test_overrides_reach_the_pattern(tmp_path):
    r = cosim("pattern", PAPER, "--set", "gait.cycle_time=2.5", "--set", "gait.cycles=2", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    trace = pd.read_csv(tmp_path / "o" / "trace.csv")
    assert trace.time.iloc[-1] == pytest.approx(2 * 2.5 + 0.2 * 2.5 + 2.5)  # from rest: 2 steps, the last double support, a ramp


BAD = [
    ("unknown key", "robot:\n  height: 0.4\n  mass: 1\n  colour: red\ngait: {cycle_time: 3, step_length: 0.12}\n", [], "robot.colour: unknown key"),
    ("wrong type", "robot: {height: 0.4, mass: 1}\ngait:\n  cycle_time: fast\n  step_length: 0.12\n", [], "gait.cycle_time"),
    ("negative height", "robot:\n  height: -0.4\n  mass: 1\ngait: {cycle_time: 3, step_length: 0.12}\n", [], "robot.height"),
    ("xed beyond Ds/2", "robot: {height: 0.4, mass: 1}\ngait: {cycle_time: 3, step_length: 0.12}\ncontrol:\n  xed: 0.07\n", [], "control.xed"),
    ("xsd override beyond Ds/2", "robot: {height: 0.4, mass: 1}\ngait: {cycle_time: 3, step_length: 0.12}\n", ["--set", "control.xsd=0.1"], "--set control.xsd"),
    ("malformed YAML", "robot: {height: 0.4, mass: [1\ngait: {}\n", [], "malformed YAML"),
    ("missing key", "robot: {height: 0.4}\ngait: {cycle_time: 3, step_length: 0.12}\n", [], "robot.mass: missing required key"),
    ("not a mapping", "- 1\n- 2\n", [], "must be a mapping"),
    # PyYAML kept the last of two equal keys silently
    ("duplicate key", "robot: {height: 0.4, mass: 1}\ngait:\n  cycle_time: 3\n  step_length: 0.12\n  cycle_time: 6\n", [],
     "s.yaml:5: gait.cycle_time: given twice (first at line 3)"),
    # a step too short for the sample rate: before, an IndexError from Eq 6's differences
    ("step shorter than its samples", "robot: {height: 0.4, mass: 1}\ngait: {cycle_time: 3, step_length: 0.12}\n",
     ["--set", "gait.cycle_time=1e-6"], "gait.sample_rate: 1000 Hz samples the step's shortest phase"),
    ("double support shorter than its samples", "robot: {height: 0.4, mass: 1}\ngait: {cycle_time: 3, step_length: 0.12}\n",
     ["--set", "gait.double_support_fraction=1e-9"], "(double support Td = 3e-09 s) fewer than 3 times"),
]


@pytest.mark.parametrize("label,text,extra,expected", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_line_exit_2_no_output(tmp_path, label, text, extra, expected):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    out = tmp_path / "out"
    r = cosim("pattern", f, *extra, "--out", out)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_error_names_the_line(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("robot:\n  height: 0.4\n  mass: 1\ngait:\n  cycle_time: -3\n  step_length: 0.12\n")
    r = cosim("pattern", f, "--out", tmp_path / "o")
    assert f"{f}:5: gait.cycle_time" in r.stderr


def test_missing_file(tmp_path):
    r = cosim("pattern", tmp_path / "nope.yaml", "--out", tmp_path / "o")
    assert r.returncode == 2 and "not found" in r.stderr and not (tmp_path / "o").exists()


def test_shipped_scenarios_validate_and_schema_is_valid():
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(schema())
    for path in (ROOT / "scenarios").glob("*.yaml"):
        s = load(path)
        assert s["gait"]["sample_rate"] > 0
        for entry in s["actuators"].values():
            assert (ROOT / entry["fmu"]).is_file(), (path.name, entry["fmu"])
    assert load(PAPER)["gait"]["cycle_time"] == 3.0


def test_unreachable_pattern_is_a_clear_error(tmp_path):
    r = cosim("pattern", PAPER, "--set", "gait.human.hip_height_min=0.25", "--set",
              "gait.human.hip_height_max=0.26", "--out", tmp_path / "o")
    assert r.returncode == 2 and "cannot reach" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def fields(sidecar_path: Path) -> dict[str, dict]:
    """A sidecar's fields by name (a Frictionless Tabular Data Resource's schema)."""
    return {f["name"]: f for f in json.loads(Path(sidecar_path).read_text())["schema"]["fields"]}


def _every_csv_has_its_columns_described(folder: Path) -> int:
    """Every CSV has its sidecar, a Tabular Data Resource that the Frictionless library reads and
    validates against the CSV itself (each value of its declared type), with each column's unit,
    description and source."""
    from frictionless import validate

    csvs = sorted(folder.rglob("*.csv"))
    for csv in csvs:
        header = csv.read_text().splitlines()[0].split(",")
        path = csv.with_name(csv.stem + ".columns.json")
        sidecar = json.loads(path.read_text())
        assert sidecar["path"] == csv.name and sidecar["profile"] == "tabular-data-resource", csv
        assert list(fields(path)) == header, csv
        for name, info in fields(path).items():
            assert info["unit"] and info["description"] and info["source"], (csv, name, info)
        report = validate(str(path))
        assert report.valid, (csv, report.flatten(["rowNumber", "fieldName", "type", "note"])[:5])
    return len(csvs)


def test_every_csv_has_a_sidecar_with_units_descriptions_and_sources(tmp_path):
    # pattern, simulation (SMA FMUs: their outputs' units come from the modelDescription) and a
    # filter run with a stable best (the delay's idealisation at Tc = 8 s, helpers: best/ has real.csv)
    assert cosim("pattern", PAPER, "--out", tmp_path / "p").returncode == 0
    r = cosim("simulate", PAPER, "--set", "plant.gif=false", "--set", "gait.cycles=1", *PAPERS_SET, "--out", tmp_path / "s")
    assert r.returncode in (0, 4), r.stderr
    delay = ROOT / "scenarios" / "paper_delay.yaml"
    r = cosim("run", delay, "--set", "gait.cycle_time=8", "--set", "filter.resolution=0.025", *PAPERS_SET,
              *DELAY_IDEAL_SET, "--quiet", "--out", tmp_path / "r")
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "r" / "best" / "real.csv").is_file()
    counts = [_every_csv_has_its_columns_described(tmp_path / k) for k in ("p", "s", "r")]
    assert counts[0] == 2 and counts[1] >= 4 and counts[2] >= 5, counts
    sim = fields(tmp_path / "s" / "simulation.columns.json")
    assert sim["knee_r.T_out"] == {"name": "knee_r.T_out", "type": "number", "unit": "K", "description": "wire temperature",
                                   "source": "FMU SMAJointActuator.fmu (SMAActuators.SMAJointActuator)"}
    assert sim["tau_knee_r"]["unit"] == "N.m" and sim["time"]["unit"] == "s" and sim["contact_r"]["unit"] == "1"


def test_every_summary_records_its_provenance(tmp_path):
    """cosim's version, the commit, Python's and the libraries' versions, each FMU's SHA-256."""
    import hashlib

    from cosim import __version__

    r = cosim("pattern", ROOT / "scenarios" / "flat.yaml", "--out", tmp_path / "p")
    assert r.returncode == 0, r.stderr
    prov = json.loads((tmp_path / "p" / "summary.json").read_text())["provenance"]
    assert prov["cosim_version"] == __version__ and prov["python"].count(".") == 2
    assert prov["packages"]["fmpy"] and prov["packages"]["pybullet"] and prov["packages"]["numpy"]
    fmu = ROOT / "fmus" / "TransportDelayJoint.fmu"
    assert prov["fmus_sha256"][str(fmu)] == hashlib.sha256(fmu.read_bytes()).hexdigest()
    assert prov["git_commit"] is None or len(prov["git_commit"].split("+")[0]) == 40


def test_a_copied_scenario_points_at_the_installed_schema_and_fmus_info_finds_the_projects_fmus(tmp_path):
    from cosim.scenario import SCHEMA_PATH

    r = subprocess.run([sys.executable, "-m", "cosim", "scenarios", "copy", "paper", "mine.yaml"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    first = (tmp_path / "mine.yaml").read_text().splitlines()[0]
    assert first == f"# yaml-language-server: $schema={SCHEMA_PATH.as_uri()}" and SCHEMA_PATH.is_file()
    r = subprocess.run([sys.executable, "-m", "cosim", "fmus", "info", "fmus/DCMotorJoint.fmu"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0 and "SMAActuators.DCMotorJoint" in r.stdout, r.stderr


def test_the_generated_reference_pages_are_up_to_date():
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_reference.py"), "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr


def test_the_generated_fmu_pages_are_up_to_date(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_fmu_pages.py"), "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    # and the check can fail: a page edited by hand is reported
    page = ROOT / "docs" / "fmus" / "DCMotorJoint.md"
    text = page.read_text()
    try:
        page.write_text(text + "edited\n")
        r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_fmu_pages.py"), "--check"], capture_output=True,
                           text=True)
        assert r.returncode == 1 and "DCMotorJoint.md: out of date" in r.stderr
    finally:
        page.write_text(text)
