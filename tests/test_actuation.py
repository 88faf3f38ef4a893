"""The scenario's actuators section, interpreted once: specs, standalone siblings, wire joints,
shared instances, and mappings checked before anything is instantiated."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.actuation.spec import actuator_specs, instance_groups, wire_joints
from cosim.fmi.fmu import FmuError, open_fmu
from cosim.model.body import JOINTS
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]


def entries_with(s, **changes):
    entries = {j: dict(e) for j, e in s.scenario["actuators"].items()}
    for joint, change in changes.items():
        entries[joint].update(change)
    return entries


def test_each_joint_gets_its_fmu_its_standalone_sibling_and_its_wire():
    specs = actuator_specs(load(ROOT / "scenarios" / "paper.yaml")["actuators"])
    assert list(specs) == list(JOINTS)
    for spec in specs.values():
        assert spec.interface.model_name == "SMAActuators.SMAJointActuator" and spec.kind == "cs"
        assert spec.standalone.model_name == "SMAActuators.SMAJointStandalone"
    assert set(wire_joints(specs)) == set(JOINTS) and wire_joints(specs)["knee_r"]["d"] == 100e-6
    dc = actuator_specs(load(ROOT / "scenarios" / "paper_dc.yaml")["actuators"])
    assert all(s.standalone is None for s in dc.values()) and wire_joints(dc) == {}
    assert dc["hip_r"].parameters["K_p"] == 50.0


def test_open_fmu_is_cached_by_path_and_content(tmp_path):
    first = open_fmu("fmus/DCMotorJoint.fmu")
    assert open_fmu("fmus/DCMotorJoint.fmu") is first
    copy = tmp_path / "x.fmu"
    copy.write_bytes((ROOT / "fmus" / "DCMotorJoint.fmu").read_bytes())
    a = open_fmu(copy)
    copy.write_bytes((ROOT / "fmus" / "FirstOrderLagJoint.fmu").read_bytes())  # replaced at the same path
    b = open_fmu(copy)
    assert a.model_name == "SMAActuators.DCMotorJoint" and b.model_name == "SMAActuators.FirstOrderLagJoint"


def test_joints_sharing_an_instance_must_name_one_fmu(paper):
    s, _ = paper
    leg = {f"{part}_l": {"fmu": "fmus/DCMotorLeg.fmu", "instance": "leg_l",
                         "variables": {"theta_ref": f"q_set_{part}", "theta": f"q_{part}", "omega": f"w_{part}",
                                       "tau": f"torque_{part}"}} for part in ("hip", "knee", "ankle")}
    groups = instance_groups(actuator_specs(entries_with(s, **leg)))
    assert [spec.joint for spec in groups["leg_l"]] == ["hip_l", "knee_l", "ankle_l"]
    leg["ankle_l"] = {"fmu": "fmus/DCMotorJoint.fmu", "instance": "leg_l"}
    with pytest.raises(FmuError, match="actuators.ankle_l: shares instance 'leg_l' with hip_l but names another FMU"):
        actuator_specs(entries_with(s, **leg))


def test_a_bad_mapping_fails_before_stepping(paper):
    s, _ = paper
    bad = entries_with(s, knee_l={"variables": {"theta_ref": "theta_demand", "theta": "theta", "omega": "omega", "tau": "tau"}})
    with pytest.raises(FmuError, match=r"SMAJointActuator\.fmu: has no variable 'theta_demand' "
                                       r"\(theta_ref of joint knee_l, actuators\.knee_l\.variables\.theta_ref\)"):
        actuator_specs(bad)
    with pytest.raises(FmuError, match=r"no such FMU"):
        actuator_specs(entries_with(s, hip_r={"fmu": "fmus/Missing.fmu"}))




def test_an_fmu_replaced_at_the_same_path_is_instantiated_anew(tmp_path):
    from cosim.fmi.instance import FmuInstance

    path = tmp_path / "actuator.fmu"
    outputs = {}
    for source in ("DCMotorJoint.fmu", "FirstOrderLagJoint.fmu"):
        path.write_bytes((ROOT / "fmus" / source).read_bytes())
        inst = FmuInstance(open_fmu(path), "a", ["theta_ref", "theta", "omega"], ["tau"])
        inst.input_values[:] = [0.2, 0.0, 0.0]
        inst.reset()  # a stale unzipped binary would refuse the new modelDescription's token
        outputs[source] = float(inst.outputs()[0])
        inst.close()
    assert outputs["DCMotorJoint.fmu"] == pytest.approx(1.0)  # K_p 5 x 0.2
    assert outputs["FirstOrderLagJoint.fmu"] == pytest.approx(0.0)  # its lag starts at 0
