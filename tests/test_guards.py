"""Guards against bad input and torn state (part of the robustness issue): non-finite numbers,
an FMU whose modelDescription has a long preamble, a torn journal line, the fall in the trace,
the `failed` verdict, FMUs changed under a resumed sweep."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from helpers import PAPERS_SET

from cosim.filter.candidate import CandidateResult, Status
from cosim.filter.journal import Journal
from cosim.fmi.fmu import open_fmu

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


def cosim(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "cosim", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_a_non_finite_number_is_refused_naming_the_key(value, tmp_path):
    run = cosim("pattern", str(PAPER), "--set", f"robot.height={value}", "--out", str(tmp_path / "out"))
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "robot.height" in run.stderr and "finite" in run.stderr
    assert not (tmp_path / "out").exists()
    text = PAPER.read_text().replace("mass: 1.0", f"mass: {value}")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    run = cosim("pattern", str(bad), "--out", str(tmp_path / "out"))
    assert run.returncode == 2 and "robot.mass" in run.stderr and "bad.yaml:" in run.stderr


def test_a_long_comment_before_the_root_element_is_no_obstacle(tmp_path):
    source = ROOT / "fmus" / "DCMotorJoint.fmu"
    target = tmp_path / "commented.fmu"
    with zipfile.ZipFile(source) as z, zipfile.ZipFile(target, "w") as out:
        for item in z.infolist():
            data = z.read(item)
            if item.filename == "modelDescription.xml":
                head, body = data.split(b"\n", 1)
                data = head + b"\n<!-- " + b"a comment of a tool that generated this FMU " * 20 + b"-->\n" + body
            out.writestr(item, data)
    interface = open_fmu(target)
    assert interface.fmi_version == "2.0" and "tau" in interface.variables


def test_a_torn_journal_line_is_dropped_and_the_next_row_starts_fresh(tmp_path):
    journal = Journal(tmp_path / "candidates.jsonl")
    journal.append(CandidateResult(0.0, 0.0, Status.UNREACHABLE, reason="first"))
    with open(journal.path, "a") as f:
        f.write('{"xed_m": 0.01, "xsd_m": 0.0, "sta')  # a kill in mid-write
    journal.append(CandidateResult(0.02, 0.0, Status.UNSTABLE_PATTERN, reason="after the tear"))
    rows = journal.read()
    assert sorted(r.reason for r in rows.values()) == ["after the tear", "first"]
    assert all(json.loads(line) for line in journal.path.read_text().splitlines()[-1:])


def test_the_fall_is_in_the_trace_even_between_two_samples(paper, tmp_path):
    from cosim.actuation.spec import actuator_specs
    from cosim.master.runs import simulate_pattern

    s, pattern = paper
    entries = {j: dict(e, fmu="fmus/DCMotorJoint.fmu", parameters={"K_p": 0.0, "K_d": 0.0})
               for j, e in s.scenario["actuators"].items()}
    run = simulate_pattern(s, pattern, actuator_specs(entries), time_step=1e-3, output_every=997, work=tmp_path,
                           warmup=0.0)
    assert run.result.fallen
    assert run.table["fallen"][-1] == 1.0 and run.table["time"][-1] == pytest.approx(run.result.time)


def test_a_sweep_whose_candidates_all_fail_in_their_fmus_says_failed_not_too_fast(tmp_path):
    # a drift-correction rate within its declared range (min 0) but absurd: the wire's first step
    # overflows, in every candidate (a zero diameter did this until the FMUs refused it)
    overrides = ["--set", "filter.resolution=0.03", *PAPERS_SET] + [a for j in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l",
                                                                    "ankle_l")
                                                         for a in ("--set", f"actuators.{j}.parameters.k_xi=1e300")]
    run = cosim("run", str(PAPER), "--out", str(tmp_path / "run"), "--quiet", "--workers", "1", *overrides)
    assert run.returncode == 5, run.stdout + run.stderr
    assert run.stdout.startswith("FAILED") and "fmu_error" in run.stdout
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["verdict"] == "failed" and summary["counts"]["fmu_error"] > 0


def test_resume_refuses_an_fmu_changed_since_the_sweep_began(tmp_path):
    fmu = tmp_path / "joint.fmu"
    shutil.copyfile(ROOT / "fmus" / "DCMotorJoint.fmu", fmu)
    swap = [a for j in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
            for a in ("--set", f"actuators.{j}.fmu={fmu}")]
    args = ["run", str(PAPER), "--out", str(tmp_path / "run"), "--quiet", "--set", "filter.resolution=0.06", *swap]
    assert cosim(*args).returncode in (0, 3)
    shutil.copyfile(ROOT / "fmus" / "FirstOrderLagJoint.fmu", fmu)  # same interface, another model
    again = cosim(*args, "--resume")
    assert again.returncode == 2 and "has changed since the sweep" in again.stderr and str(fmu) in again.stderr


@pytest.mark.parametrize("where", ["/", "~", "a_file"])
def test_out_refuses_the_root_the_home_folder_and_a_file(where, tmp_path):
    target = {"/": "/", "~": str(Path.home()), "a_file": str(tmp_path / "a_file")}[where]
    (tmp_path / "a_file").write_text("mine")
    run = cosim("pattern", str(PAPER), "--out", target)
    assert run.returncode == 2 and run.stderr.startswith("cosim: error: --out") and run.stderr.count("\n") == 1
    assert (tmp_path / "a_file").read_text() == "mine"


def test_a_second_run_into_a_folder_in_use_is_refused(tmp_path):
    import fcntl

    out = tmp_path / "busy"
    out.mkdir()
    with open(out / ".cosim.lock", "a") as held:  # what a running cosim holds
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        run = cosim("pattern", str(PAPER), "--out", str(out))
        assert run.returncode == 2 and "another cosim run is writing there now" in run.stderr
    assert not (out / "summary.json").exists()
    assert cosim("pattern", str(PAPER), "--out", str(out)).returncode == 0  # released: the lock is not stale


def test_a_yaml_alias_bomb_is_refused_without_expanding_it(tmp_path):
    levels = ["a: &a {x: 1, y: 1}"]
    for k, name in enumerate("bcdefg"):
        prev = "abcdefg"[k]
        levels.append(f"{name}: &{name} {{" + ", ".join(f"{prev}{i}: *{prev}" for i in range(9)) + "}")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(levels) + "\n")
    run = cosim("pattern", str(bomb), "--out", str(tmp_path / "out"))
    assert run.returncode == 2 and "expands to" in run.stderr and "aliases" in run.stderr
    assert not (tmp_path / "out").exists()



def test_pool_workers_die_with_a_killed_parent(tmp_path):
    import os
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(PAPER), "--out", str(tmp_path / "run"), "--quiet",
                             "--workers", "2", "--set", "filter.resolution=0.02"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = tmp_path / "run" / "candidates.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not journal.exists():
        time.sleep(0.05)

    def children():
        found = []
        for pid in os.listdir("/proc"):
            if pid.isdigit():
                try:
                    with open(f"/proc/{pid}/stat") as f:
                        if int(f.read().rsplit(")", 1)[1].split()[1]) == proc.pid:
                            found.append(int(pid))
                except OSError:
                    pass
        return found

    workers = children()
    assert workers, "the pool's workers had not started"
    os.kill(proc.pid, signal.SIGKILL)  # the parent only, not its process group
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(os.path.exists(f"/proc/{w}") and
                                         open(f"/proc/{w}/stat").read().split()[2] != "Z" for w in workers):
        time.sleep(0.1)
    alive = [w for w in workers if os.path.exists(f"/proc/{w}") and open(f"/proc/{w}/stat").read().split()[2] != "Z"]
    assert not alive


@pytest.mark.parametrize("setting, what", [("filter.resolution=1e-6", "candidates 3.6e+09"),
                                           ("filter.resolution=1e-4", "candidates 3.61e+05"),
                                           ("plant.time_step=1e-9", "steps (the pattern's duration / plant.time_step) 1.26e+10"),
                                           ("gait.cycles=1000", "samples (gait.cycles x cycle_time x sample_rate) 3e+06")])
def test_a_run_too_large_is_refused_before_it_starts_with_the_numbers_and_the_override(setting, what, tmp_path):
    import time

    start = time.perf_counter()
    run = cosim("run", str(PAPER), "--out", str(tmp_path / "run"), "--quiet", "--set", setting)
    assert run.returncode == 2 and what in run.stderr and "limits.allow_large=true" in run.stderr
    assert run.stderr.count("\n") == 1 and not (tmp_path / "run").exists()
    assert time.perf_counter() - start < 30  # refused, not attempted (a generous bound: it takes ~2 s)


def test_the_size_override_lets_a_large_scenario_through():
    from cosim.scenario import load

    scenario = load(PAPER, ["filter.resolution=1e-4", "limits.allow_large=true"])
    assert scenario["limits"]["allow_large"] is True


def test_an_actuator_parameter_outside_the_fmus_bounds_is_one_line_and_no_output(tmp_path):
    run = cosim("simulate", "scenarios/paper_dc.yaml", "--set", "actuators.knee_r.parameters.K_p=-5",
                "--out", str(tmp_path / "out"))
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0
    assert "DCMotorJoint.fmu: parameter 'K_p' of actuators.knee_r.parameters: -5.0 is below its min 0.0" in run.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command, key", [("run", "actuators.hip_l.parameters.l0"),
                                          ("simulate", "actuators.knee_r.parameters.d")])
def test_a_zero_wire_length_or_diameter_is_refused_before_any_run(tmp_path, command, key):
    """FMI's bounds are inclusive: the SMA FMUs declare the quantities that divide their
    equations with min 1e-60 (Modelica.Constants.small), so a 0 that gave NaN at the first step
    (and, in `cosim run`, a crashed worker per candidate) is the scenario's one-line mistake."""
    run = cosim(command, "scenarios/paper.yaml", "--set", f"{key}=0", "--out", str(tmp_path / "out"))
    assert run.returncode == 2 and run.stderr.strip().count("\n") == 0, run.stderr[-2000:]
    joint, name = key.split(".")[1], key.split(".")[-1]
    assert f"SMAJointActuator.fmu: parameter '{name}' of actuators.{joint}.parameters: 0.0 is not positive" in run.stderr
    assert not (tmp_path / "out").exists()


def test_numbers_in_exponent_form_are_numbers_in_a_file_and_in_an_override(tmp_path):
    """YAML 1.2 reads 172e6 as a number; PyYAML follows YAML 1.1, where it would be the string
    '172e6' and fail the schema (measured: `max_stress: 172e6` was refused as not a number).  A
    whole float for an integer key is an int (np.linspace refused plant.paper_contact.segments=1e1)."""
    from cosim.scenario import load

    text = PAPER.read_text().replace("  max_voltage: 18.0   # V", "  max_voltage: 18.0   # V\n  max_stress: 86e6\n"
                                     "  wire_diameters: [1e-4, 1.27E-4, 2.5e-4]\n  max_wires: 1e2")
    assert "86e6" in text
    f = tmp_path / "s.yaml"
    f.write_text(text)
    s = load(f, ["gait.cycle_time=3e0", "actuation.wire_diameters=[5e-5, 1e-4]", "plant.paper_contact.segments=1e1"])
    assert s["actuation"]["max_stress"] == 86e6 and isinstance(s["actuation"]["max_stress"], float)
    assert s["gait"]["cycle_time"] == 3.0
    assert s["actuation"]["wire_diameters"] == [5e-5, 1e-4]
    assert s["actuation"]["max_wires"] == 100 and type(s["actuation"]["max_wires"]) is int
    assert type(s["plant"]["paper_contact"]["segments"]) is int
    with pytest.raises(Exception, match="max_wires"):  # not whole: not an integer
        load(f, ["actuation.max_wires=1.55e1"])
    # strings and integers keep their types, and a version-like string stays a string
    assert load(PAPER)["name"] == "paper" and type(load(PAPER)["gait"]["sample_rate"]) is int
    assert load(f, ["name=1.2.3"])["name"] == "1.2.3"


@pytest.mark.parametrize("setting,expected", [
    ("actuation.wire_diameters=[1e-4, -1e-4]", "--set actuation.wire_diameters.1: -0.0001 is less than or equal to "
                                                "the minimum of 0"),
    ("actuators.bogus.fmu=x.fmu", "--set actuators.bogus: unknown key"),  # a section only the override made
])
def test_an_error_inside_an_overridden_value_names_the_override(setting, expected, tmp_path):
    """A bad item of a list given with --set, or an unknown section an override made, is the
    override's, not the scenario file's line (before, both named paper.yaml)."""
    run = cosim("pattern", str(PAPER), "--set", setting, "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and not (tmp_path / "o").exists()
    assert run.stderr.strip() == f"cosim: error: {expected}", run.stderr


@pytest.mark.parametrize("setting,expected", [
    ("filter.speed_limit.min_cycle_time=50", "filter.speed_limit.min_cycle_time: 50 s is not below the longest cycle "
                                              "time to try, 3 s (gait.cycle_time)"),
    ("filter.speed_limit.max_cycle_time=0.1", "min_cycle_time: 0.3 s is not below the longest cycle time to try, "
                                               "0.1 s (filter.speed_limit.max_cycle_time)"),
    ("filter.speed_limit.min_cycle_time=1e-5", "filter.speed_limit.min_cycle_time = 1e-05 s: "),
    ("filter.speed_limit.max_cycle_time=-1", "--set filter.speed_limit.max_cycle_time: -1 is less than or equal"),
])
def test_a_speed_limit_bracket_that_cannot_be_searched_is_refused_before_any_candidate_runs(setting, expected, tmp_path):
    """Before, an inverted bracket ran the longest end and answered 'too fast' (exit 3), and a
    negative longest cycle time was blamed on gait.cycle_time."""
    run = cosim("speed-limit", str(PAPER), "--set", setting, "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and not (tmp_path / "o").exists(), run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], run.stderr


@pytest.mark.parametrize("status", [s.value for s in Status])
def test_the_surface_figure_marks_every_status_without_a_warning(status):
    """A sweep whose candidates all timed out drew no marker and matplotlib warned on stderr
    ('No artists with labels found to put in legend'), a second line after the verdict."""
    import warnings

    import matplotlib
    import numpy as np
    import pandas as pd

    matplotlib.use("Agg")
    from cosim.outputs.figures import surface_figure

    surface = pd.DataFrame({"xed_m": [0.0, 0.0, 0.04, 0.04], "xsd_m": [0.0, 0.04, 0.0, 0.04], "status": [status] * 4,
                            "margin_planned_m": [0.01, np.nan, 0.02, 0.0], "margin_real_m": [0.005, np.nan, 0.01, -0.01]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = surface_figure(surface, "t")
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels == [status] + (["best"] if status == "stable" else [])


@pytest.mark.parametrize("args,expected", [
    (["run", "--workers", "0"], "--workers 0: must be at least 1"),
    (["speed-limit", "--workers", "-3"], "--workers -3: must be at least 1"),
    (["run", "--executor", "dask"], "--executor dask needs --scheduler ADDRESS"),
])
def test_an_executor_that_cannot_run_is_refused_before_the_sweep_writes(args, expected, tmp_path):
    """Before, --workers 0 or -3 ran on every core, and dask without a scheduler left a lock
    and sweep.json in --out."""
    out = tmp_path / "o"
    run = cosim(args[0], str(PAPER), *args[1:], "--out", str(out))
    assert run.returncode == 2 and not out.exists(), run.stderr
    assert run.stderr.strip().splitlines() == [f"cosim: error: {expected}" + run.stderr.strip().split(expected, 1)[1]]


def test_bench_refuses_a_step_count_below_one():
    run = cosim("bench", str(PAPER), "--steps", "0")
    assert run.returncode == 2 and "--steps: 0: must be at least 1" in run.stderr and "Traceback" not in run.stderr


def test_flat_feet_with_a_roll_angle_is_one_line(tmp_path):
    run = cosim("pattern", str(PAPER), "--set", "gait.feet=flat", "--set", "gait.human.toe_off_angle=0.3",
                "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and not (tmp_path / "o").exists()
    assert run.stderr.strip().splitlines() == [
        f"cosim: error: {PAPER}: gait.human.toe_off_angle = 0.3 rad contradicts gait.feet = flat (its feet have no "
        "roll; leave it out, or set gait.feet: rolling)"]


# ---------------------------------------------------------------- basics and hostile files

def test_version_and_a_closed_pipe():
    from cosim import __version__

    run = cosim("--version")
    assert run.returncode == 0 and run.stdout.strip() == f"cosim {__version__}"
    piped = subprocess.run(f"{sys.executable} -m cosim schema | head -1", shell=True, capture_output=True, text=True,
                           cwd=ROOT)
    assert piped.stdout == "{\n" and piped.stderr == "", piped.stderr


def test_an_unknown_key_gets_a_close_match_and_python_names_keys_not_flags(tmp_path):
    import cosim as api
    from cosim.scenario import ScenarioError, ScenarioNotFound

    run = cosim("pattern", str(PAPER), "--set", "gait.cycle_tme=3", "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and run.stderr.strip() == \
        "cosim: error: --set gait.cycle_tme: unknown key (did you mean gait.cycle_time?)"
    with pytest.raises(ValueError, match=r"^override gait\.cycle_tme: unknown key \(did you mean gait\.cycle_time\?\)$"):
        api.load_scenario("paper", {"gait.cycle_tme": 3})
    with pytest.raises(ScenarioError, match="^override gait.cycle_time: "):
        api.load_scenario("paper", ["gait.cycle_time=-1"])
    with pytest.raises(FileNotFoundError) as missing:
        api.load_scenario(tmp_path / "nowhere.yaml")
    assert isinstance(missing.value, ScenarioNotFound) and "scenario file not found" in str(missing.value)


@pytest.mark.parametrize("kind", ["block", "flow"])
def test_a_scenario_nested_too_deep_is_one_line(tmp_path, kind):
    deep = tmp_path / "deep.yaml"
    if kind == "block":
        deep.write_text("".join(" " * i + f"k{i}:\n" for i in range(200)) + " " * 200 + "x: 1\n")
    else:
        deep.write_text("robot: " + "[" * 20000 + "]" * 20000 + "\n")
    run = cosim("pattern", str(deep), "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "nested" in run.stderr and "64" in run.stderr and not (tmp_path / "o").exists()


def _fmu_with(tmp_path, name: str, change) -> Path:
    """A copy of the project's DC-motor FMU with ``change(members) -> members`` applied."""
    import zipfile

    source = ROOT / "fmus" / "DCMotorJoint.fmu"
    with zipfile.ZipFile(source) as z:
        members = {i.filename: z.read(i.filename) for i in z.infolist()}
    target = tmp_path / name
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for filename, data in change(members).items():
            z.writestr(filename, data)
    return target


def test_an_fmu_that_would_unpack_too_far_is_refused_before_unpacking(tmp_path):
    import time

    bomb = _fmu_with(tmp_path, "bomb.fmu", lambda m: dict(m, **{"resources/padding.bin": b"\0" * (64 * 2 ** 20)}))
    assert bomb.stat().st_size < 2 * 2 ** 20  # 64 MiB of zeros packs to well under 1 MiB
    start = time.perf_counter()
    run = cosim("fmus", "info", str(bomb))
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "resources/padding.bin unpacks" in run.stderr and "67108864 bytes" in run.stderr and "at most 1000 times" in run.stderr
    assert time.perf_counter() - start < 30  # (no unpacking: the check reads the zip's directory)


def test_a_model_description_with_entities_is_refused_naming_them(tmp_path):
    def doctype(members):
        xml = members["modelDescription.xml"].decode()
        head, rest = xml.split("?>", 1) if xml.startswith("<?xml") else ("", xml)
        bomb = '<!DOCTYPE fmiModelDescription [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>'
        return dict(members, **{"modelDescription.xml": ((head + "?>") if head else "") + bomb + rest})

    run = cosim("fmus", "info", str(_fmu_with(tmp_path, "entities.fmu", doctype)))
    assert run.returncode == 2 and "modelDescription.xml holds a DOCTYPE" in run.stderr, run.stderr
    assert "FMI version" not in run.stderr
