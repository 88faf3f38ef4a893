"""A sweep survives its FMUs: hostile builds of DCMotorJoint (the project's C layer compiled with
-DCOSIM_HOSTILE) abort, segfault, hang, output NaN, refuse instantiation or fail a doStep once
their time reaches 50 ms.  Each runs through `cosim run` on a small grid with 2 workers: the sweep
finishes, the candidates that reached the actuators carry the status and a reason naming the FMU,
the instance and the last call, and the verdict is `failed` (exit 5)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from helpers import DC_WALK

from cosim.fmubuild.build import HOSTILE_MODES, build_hostile

ROOT = Path(__file__).resolve().parents[1]
DC = ROOT / "scenarios" / "paper_dc.yaml"
# a 3 x 3 grid of a DC walk from rest (helpers.DC_WALK's gait, 10 cm steps): 3 unreachable, 2
# unstable in their plan and 4 that reach the actuators (measured with the healthy FMU)
GRID = [a for o in [*DC_WALK[:5], "gait.step_length=0.10", "filter.resolution=0.0166666667"] for a in ("--set", o)]
CANDIDATES, REACHING = 9, 4

# the flat-footed DC walk's fast path is the chain (filter.real_trajectory: auto), its FMU instances "chain"
EXPECTED = {  # mode -> (status, words of the reason)
    "abort": ("fmu_crash", ["died (SIGABRT)", "instance chain", "last call doStep at t = "]),
    "segfault": ("fmu_crash", ["died (SIGSEGV)", "instance chain", "last call doStep at t = "]),
    "hang": ("fmu_timeout", ["no result after 10 s", "instance chain", "last call doStep at t = "]),
    "nan": ("fmu_error", ["(instance chain): the torque of knee_r or its derivative is not finite (nan)"]),
    "instantiate": ("fmu_error", ["instantiation failed", "instantiation refused"]),
    "step_error": ("fmu_error", ["the step failed", "doStep fails"]),
}


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    return {mode: build_hostile(ROOT / "modelica", folder / mode, "DCMotorJoint", mode) for mode in HOSTILE_MODES}


def cosim(*args):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True, text=True, cwd=ROOT)


@pytest.mark.parametrize("mode", sorted(EXPECTED))
def test_a_hostile_fmu_ends_its_candidates_not_the_sweep(hostile, tmp_path, mode):
    out = tmp_path / "run"
    # the timeout ends only the hang (which must reach its doStep first: 10 s leaves room on a slow
    # or busy machine); the others must end by themselves
    r = cosim("run", DC, *GRID, "--set", f"actuators.knee_r.fmu={hostile[mode]}", "--set",
              f"filter.candidate_timeout={10 if mode == 'hang' else 120}", "--workers", "2", "--out", out)
    status, words = EXPECTED[mode]
    assert r.returncode == 5, r.stderr
    message = [line for line in r.stdout.splitlines() + r.stderr.splitlines() if line.startswith("FAILED")]
    assert len(message) == 1 and f"{REACHING} {status}" in message[0], r.stdout + r.stderr
    surface = pd.read_csv(out / "surface.csv")
    assert len(surface) == CANDIDATES  # the sweep finished
    hit = surface[surface.status == status]
    assert len(hit) == REACHING and set(surface.status) <= {status, "unstable_pattern", "unreachable"}
    for reason in hit.reason:
        assert str(hostile[mode]) in reason or mode == "nan" and "DCMotorJoint.fmu" in reason, reason
        for w in words:
            assert w in reason, reason
        if "last call doStep at t = " in reason:  # the step that reached 50 ms (the fast path's warm-up holds 2 s in one)
            assert float(re.search(r"last call doStep at t = ([\d.e+-]+) s", reason).group(1)) >= 0.05, reason
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"] == "failed" and summary["counts"][status] == REACHING


def test_resume_records_the_crash_and_never_runs_it_again(hostile, tmp_path):
    out = tmp_path / "run"
    args = ["run", DC, *GRID, "--set", f"actuators.knee_r.fmu={hostile['abort']}", "--workers", "2", "--out", out]
    assert cosim(*args).returncode == 5
    journal = (out / "candidates.jsonl").read_text().splitlines()
    before = pd.read_csv(out / "surface.csv")
    r = cosim(*args, "--resume")
    assert r.returncode == 5, r.stderr
    assert (out / "candidates.jsonl").read_text().splitlines() == journal  # nothing evaluated again
    pd.testing.assert_frame_equal(pd.read_csv(out / "surface.csv"), before)


def test_the_isolated_sweep_equals_the_plain_pool(tmp_path):
    # the watched workers compute what a plain process pool computes (same rows, same numbers); the
    # executors do not depend on the judge: the one-joint fast path, the faster of the two
    a, b = tmp_path / "watched", tmp_path / "pool"
    for out, executor in ((a, "process"), (b, "pool")):
        r = cosim("run", DC, *GRID, "--set", "filter.real_trajectory=standalone", "--executor", executor,
                  "--workers", "2", "--out", out)
        assert r.returncode in (0, 3), r.stderr
    pd.testing.assert_frame_equal(pd.read_csv(a / "surface.csv"), pd.read_csv(b / "surface.csv"))


@pytest.fixture(scope="module")
def hostile_late(tmp_path_factory):
    # misbehaving at 2.2 s of FMU time: 0.2 s into the walk, after the 2 s warm-up (1 us early: the
    # FMU's clock is a sum of steps, and 2.0 + 800 x 0.25 ms may round just below 2.2)
    folder = tmp_path_factory.mktemp("hostile_late")
    return {mode: build_hostile(ROOT / "modelica", folder / mode, "DCMotorJoint", mode, at_time=2.2 - 1e-6)
            for mode in ("abort", "segfault", "hang", "nan", "step_error")}


SIMULATE = {  # mode -> (late build?, first words of the one stderr line, words it holds)
    "abort": (True, "cosim: fmu_crash: ", ["died (SIGABRT)", "instance knee_r", "doStep at t = 2.2 s"]),
    "segfault": (True, "cosim: fmu_crash: ", ["died (SIGSEGV)", "instance knee_r", "doStep at t = 2.2 s"]),
    "hang": (True, "cosim: fmu_timeout: ", ["no result after 30 s", "instance knee_r", "doStep at t = 2.2 s"]),
    # the walk's time first (0.2 s after the 2 s warm-up), then the FMU's message with its own time
    "nan": (True, "fmu error at t = 0.", ["the torque of knee_r is not finite (nan)"]),
    "step_error": (True, "fmu error at t = 0.", ["the step failed at t = 2.2", "doStep fails at t = 2.2"]),
    "instantiate": (False, "fmu error at t = 0.000 s (", ["instantiation refused"]),
}


@pytest.mark.parametrize("mode", sorted(SIMULATE))
def test_simulate_survives_a_hostile_fmu_with_the_trace_so_far(hostile, hostile_late, tmp_path, mode):
    late, first, words = SIMULATE[mode]
    fmu = (hostile_late if late else hostile)[mode]
    out = tmp_path / "sim"
    r = cosim("simulate", DC, "--set", f"actuators.knee_r.fmu={fmu}", "--set", "plant.gif=false",
              "--set", f"filter.candidate_timeout={30 if mode == 'hang' else 120}", "--out", out)
    assert r.returncode == 4, r.stderr
    lines = [line for line in r.stderr.splitlines() if not line.startswith("pybullet build time")]
    assert len(lines) == 1 and lines[0].startswith(first), r.stderr
    assert str(fmu) in lines[0] and all(w in lines[0] for w in words), lines[0]
    trace = pd.read_csv(out / "simulation.csv") if late else None
    summary = json.loads((out / "summary.json").read_text())["simulation"]
    if late:  # recorded up to the failure, 0.2 s into the walk (crashes: 4-row spills at 200 Hz)
        assert 0.15 <= trace["time"].iloc[-1] <= 0.2 + 1e-9
        assert summary["end_time_s"] == pytest.approx(trace["time"].iloc[-1], abs=5e-3)
    else:
        assert summary["end_time_s"] == 0.0


def test_no_temporary_folder_survives_a_crash_or_a_sigterm(hostile, tmp_path):
    import os
    import signal
    import time

    temp = tmp_path / "tmp"
    temp.mkdir()
    env = dict(os.environ, TMPDIR=str(temp))
    # a sweep whose workers crash (they clean up nothing themselves)
    r = subprocess.run([sys.executable, "-m", "cosim", "run", str(DC), *GRID, "--set",
                        f"actuators.knee_r.fmu={hostile['abort']}", "--workers", "2", "--out", str(tmp_path / "a")],
                       capture_output=True, text=True, cwd=ROOT, env=env)
    assert r.returncode == 5, r.stderr
    assert not [p.name for p in temp.iterdir() if p.name.startswith("cosim-")]
    # a sweep stopped by SIGTERM while its workers hang in an FMU
    p = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(DC), *GRID, "--set",
                          f"actuators.knee_r.fmu={hostile['hang']}", "--set", "filter.candidate_timeout=60",
                          "--workers", "2", "--out", str(tmp_path / "b")], cwd=ROOT, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(q.name.startswith("cosim-run-") for q in temp.iterdir()):
        time.sleep(0.2)
    time.sleep(3.0)  # the workers are inside the hanging doStep by now
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143 and "cosim: terminated" in err, err
    assert not [q.name for q in temp.iterdir() if q.name.startswith("cosim-")]


def test_a_users_mistake_met_in_a_worker_stops_the_sweep_with_its_message(monkeypatch):
    """A worker that meets the scenario's own mistake (a UserError, which evaluate_candidate
    re-raises) hands it to the parent, which raises it as a pool's worker would: not a crashed
    worker recorded against every candidate."""
    from cosim.errors import UserError
    from cosim.filter import isolation

    def mistake(*args, **kwargs):
        raise UserError("actuators.knee_r.parameters.x: wrong")

    monkeypatch.setattr(isolation, "evaluate_candidate", mistake)  # the forked workers inherit it
    with pytest.raises(UserError, match="parameters.x: wrong"):
        list(isolation.watched_pool(2, timeout=60)({}, "test", [(0.0, 0.0), (0.01, 0.0), (0.02, 0.0)], False))


def test_the_python_api_survives_a_segfaulting_fmu_and_raises(hostile_late, tmp_path):
    """cosim.simulate runs FMU code in a watched child by default: a segfault raises FmuCrash in
    the caller, which lives on (a notebook's kernel would have died); an FMU whose step fails
    raises FmuRunError rather than returning quietly."""
    script = (
        "import cosim\n"
        "from cosim.errors import FmuCrash\n"
        "from cosim.fmi.instance import FmuRunError\n"
        f"over = {{'actuators.knee_r.fmu': {str(hostile_late['segfault'])!r}, 'plant.gif': False}}\n"
        "try:\n"
        f"    cosim.simulate({str(DC)!r}, overrides=over)\n"
        "except FmuCrash as exc:\n"
        "    print('crash:', exc)\n"
        f"over['actuators.knee_r.fmu'] = {str(hostile_late['step_error'])!r}\n"
        "try:\n"
        f"    cosim.simulate({str(DC)!r}, overrides=over)\n"
        "except FmuRunError as exc:\n"
        "    print('error:', exc)\n"
        "print('alive')\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "alive" and lines[0].startswith("crash: fmu_crash: ") and "SIGSEGV" in lines[0]
    assert "instance knee_r" in lines[0] and lines[1].startswith("error: fmu error") and "doStep fails" in lines[1]
