# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# The paper's case with the paper's own actuator simplification: every joint follows its
# reference through a first-order lag whose time constant is Eq 17 of its sized wire
# (FirstOrderLagJoint; the filter's fast path runs the same FMU, coupled to each joint's load).
# `cosim speed-limit scenarios/paper_lag.yaml --out out/limit --set filter.speed_limit.min_cycle_time=3`
# finds the shortest cycle time that keeps a pattern stable with these actuators.
name: paper_lag
robot:
  height: 0.40        # m
  mass: 1.0           # kg
gait:
  cycle_time: 3.0     # s, Tc
  step_length: 0.12   # m, Ds
  double_support_fraction: 0.2
  cycles: 2.5         # steps of Tc
  human:
    hip_height_min: 0.170   # m (see paper.yaml)
    hip_height_max: 0.180   # m
control:
  xed: 0.025          # m, the paper's best pattern
  xsd: 0.015          # m
actuation:
  max_voltage: 18.0   # V
# In the full co-simulation (`cosim run --plant`, `cosim simulate`) a PD loop holds each joint at
# the model's angle; it is as stiff as the DC motors' (K_p 50 N.m/rad) so that the robot follows
# the lagged angle rather than the loop's compliance (the default K_p of 1 N.m/rad would let
# the stance leg fold under 0.6 N.m), and therefore steps at 0.25 ms, as paper_dc.yaml does.  The
# coupling is explicit, as there: stable while K_d < 2 I / h (0.1 against 0.128 N.m.s/rad at an
# ankle, whose foot is 1.6e-5 kg.m2), and converged in the step, where the implicit one at this
# step is not on flat-footed walks near an edge (at half the step its verdicts moved on most of the
# lag's disagreements with the fast path; docs/judges.md, "The co-simulation's own step").
plant:
  time_step: 0.00025          # s
  communication_step: 0.00025 # s
  coupling: explicit
actuators:
  hip_r: {fmu: fmus/FirstOrderLagJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  knee_r: {fmu: fmus/FirstOrderLagJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  ankle_r: {fmu: fmus/FirstOrderLagJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  hip_l: {fmu: fmus/FirstOrderLagJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  knee_l: {fmu: fmus/FirstOrderLagJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  ankle_l: {fmu: fmus/FirstOrderLagJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
