# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# The paper's robot with fast actuators: a DC-motor joint (PD position loop, torque limit) on
# every joint, in lockstep with the PyBullet biped.  `cosim simulate scenarios/paper_dc.yaml`
# walks the whole pattern.  K_p = 50 N.m/rad (with this K_d rule 40 falls at 5.7 s, README); K_d damps each
# joint's swing mode at a damping ratio of 0.7: 2 * 0.7 * sqrt(K_p * I), I the inertia of the
# segments the joint swings (the thigh, shank and foot about the hip, 1.9e-3 kg.m2; shank and
# foot about the knee, 3.0e-4; the foot about the ankle, 1.6e-5).  PyBullet's contact needs its
# 0.25 ms step; the coupling is explicit (torque held over a communication step) and the FMUs
# exchange at every step, which is stable while K_d < 2 I / h.  The implicit coupling gives the
# same walk exchanging every 1 ms (`--set plant.coupling=implicit --set
# plant.communication_step=0.001`, tested) but costs more here (README, the co-simulation).
name: paper_dc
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
  xed: 0.025          # m
  xsd: 0.015          # m
plant:
  time_step: 0.00025          # s
  communication_step: 0.00025 # s
  coupling: explicit
actuators:
  hip_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.43, tau_max: 5.0}}
  knee_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.17, tau_max: 5.0}}
  ankle_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.04, tau_max: 5.0}}
  hip_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.43, tau_max: 5.0}}
  knee_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.17, tau_max: 5.0}}
  ankle_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.04, tau_max: 5.0}}
