"""`cosim fmus build MY.mo --model NAME`: a user's own Modelica model through the project's build."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from cosim.fmi.fmu import open_fmu
from cosim.fmi.instance import FmuInstance

MODEL = '''package MyActuators "A user's actuator"
  model SpringJoint "A filtered PD joint"
    parameter Real K(unit = "N.m/rad", min = 0) = 20 "stiffness";
    parameter Real C(unit = "N.m.s/rad", min = 0) = 0.2 "damping";
    parameter Real T_f(unit = "s", min = 1e-60) = 0.1 "filter time constant";
    input Real theta_ref(unit = "rad") "reference";
    input Real theta(unit = "rad") "angle";
    input Real omega(unit = "rad/s") "rate";
    output Real tau(unit = "N.m") "torque";
    Real theta_f(unit = "rad", start = 0, fixed = true) "filtered reference";
  equation
    der(theta_f) = (theta_ref - theta_f) / T_f;
    tau = K * (theta_f - theta) - C * omega;
  end SpringJoint;
  model Loop "An algebraic loop"
    input Real u;
    output Real y;
    Real z;
  equation
    y = z * z + u;
    z = y * y - u;
  end Loop;
end MyActuators;
'''


def cosim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user")
    (folder / "MyJoint.mo").write_text(MODEL)
    run = cosim("fmus", "build", folder / "MyJoint.mo", "--model", "SpringJoint", "--fmus", folder / "out")
    assert run.returncode == 0, run.stderr
    return folder


def test_a_users_model_builds_to_fmi2_and_fmi3_and_steps_as_its_equations_say(built):
    from fmpy.validation import validate_fmu

    for path in (built / "out" / "SpringJoint.fmu", built / "out" / "fmi3" / "SpringJoint.fmu"):
        assert validate_fmu(str(path)) == []
        fmu = open_fmu(path)
        assert fmu.variables["tau"].unit == "N.m" and float(fmu.variables["K"].start) == 20
        # theta_ref = 1 held, theta = omega = 0: tau = K (1 - exp(-t / T_f)), the filter's own solution
        inst = FmuInstance(fmu, "user", ["theta_ref", "theta", "omega"], ["tau"], {"cs_max_step": 1e-4})
        inst.reset()
        inst.input_values[:] = [1.0, 0.0, 0.0]
        taus = []
        for _ in range(30):
            inst.step(0.01)
            taus.append(float(inst.outputs()[0]))
        inst.close()
        t = np.arange(1, 31) * 0.01
        np.testing.assert_allclose(taus, 20 * (1 - np.exp(-t / 0.1)), rtol=1e-9)


def test_a_model_the_build_cannot_take_is_one_line_naming_it_and_writes_nothing(built):
    out = built / "bad"
    for args, message in (((), "name the model to build with --model (the file has MyActuators.Loop, "
                                "MyActuators.SpringJoint)"),
                          (("--model", "Loop"), "MyActuators.Loop: algebraic loop among equations [1, 2] in y, z"),
                          (("--model", "Nope"), "no model Nope")):
        run = cosim("fmus", "build", built / "MyJoint.mo", *args, "--fmus", out)
        assert run.returncode == 2, run.stderr
        assert len(run.stderr.strip().splitlines()) == 1 and message in run.stderr, run.stderr
        assert not out.exists() or not any(out.rglob("*.fmu"))
    run = cosim("fmus", "build", built / "Missing.mo", "--fmus", out)
    assert run.returncode == 2 and "no such Modelica file" in run.stderr


RATE_FREE = '''package Rateless "A user's actuator that takes no joint rate"
  model RatelessJoint "A PD joint that estimates the rate from the angle itself"
    parameter Real K(unit = "N.m/rad", min = 0) = 50 "stiffness";
    parameter Real C(unit = "N.m.s/rad", min = 0) = 0.1 "damping";
    parameter Real T_d(unit = "s", min = 1e-60) = 0.002 "the rate estimate's filter time constant";
    input Real theta_ref(unit = "rad") "reference";
    input Real theta(unit = "rad") "angle";
    output Real tau(unit = "N.m") "torque";
    Real theta_s(unit = "rad", start = 0, fixed = true) "the angle, filtered";
  equation
    der(theta_s) = (theta - theta_s) / T_d;
    tau = K * (theta_ref - theta) - C * (theta - theta_s) / T_d;
  end RatelessJoint;
end Rateless;
'''


def test_a_users_model_built_by_the_cli_walks_in_cosim_simulate_without_a_rate_input(tmp_path):
    """The walk-through a user follows: build a model of their own with `cosim fmus build`, point
    a scenario's joints at it (omega left unmapped: it takes no rate) and run `cosim simulate`."""
    import json

    import pandas as pd
    import yaml

    from cosim.model.body import JOINTS

    (tmp_path / "Rateless.mo").write_text(RATE_FREE)
    run = cosim("fmus", "build", tmp_path / "Rateless.mo", "--fmus", tmp_path / "fmus")
    assert run.returncode == 0, run.stderr
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    scenario = yaml.safe_load((root / "scenarios" / "flat.yaml").read_text())  # a gait ideal tracking walks
    scenario["actuators"] = {j: {"fmu": "fmus/RatelessJoint.fmu", "variables": {"omega": None}} for j in JOINTS}
    scenario["gait"]["cycles"] = 1
    # (xed, xsd) = (1.5, 0) cm: flat.yaml's own (1, 1) cm rests the robot on a heel edge (its ZMP
    # 0.01 mm inside on this model), a walk the verdict does not pass
    scenario["control"] = {"xed": 0.015, "xsd": 0.0}
    scenario.setdefault("plant", {})["gif"] = False
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump(scenario))
    run = cosim("simulate", tmp_path / "mine.yaml", "--out", tmp_path / "out", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())["simulation"]
    assert summary["status"] == "ok" and summary["stable"], (summary["verdict_reason"], summary["margin_m"])  # it walks, by the walk's verdict
    sim = pd.read_csv(tmp_path / "out" / "simulation.csv")
    assert sim["knee_r.tau"].abs().max() > 0.1  # the user's FMU carried the knee
    # with omega mapped to a variable it lacks, the mapping is refused naming the way out
    scenario["actuators"]["knee_r"]["variables"] = {}
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(scenario))
    run = cosim("simulate", tmp_path / "bad.yaml", "--out", tmp_path / "bad", cwd=tmp_path)
    assert run.returncode == 2 and "variables.omega: null" in run.stderr, run.stderr
