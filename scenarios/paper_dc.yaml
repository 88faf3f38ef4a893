# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# The paper's robot with fast actuators: a DC-motor joint (PD position loop, torque limit) on
# every joint, in lockstep with the PyBullet biped.  `cosim simulate scenarios/paper_dc.yaml`
# walks the whole pattern.  PyBullet's contact needs its 0.25 ms step; the coupling is explicit
# (torque held over a communication step), so the FMUs exchange at every step: the PD's damping
# must stay below 2 I/h for the foot's small inertia.  The implicit coupling gives the same walk
# (within 1.3 % of each joint's range, measured) and lets the FMUs exchange every 1 ms (tested),
# but costs 1.3-1.8 times as much here (README, the co-simulation).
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
  hip_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1, tau_max: 5.0}}
  knee_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1, tau_max: 5.0}}
  ankle_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1, tau_max: 5.0}}
  hip_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1, tau_max: 5.0}}
  knee_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1, tau_max: 5.0}}
  ankle_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1, tau_max: 5.0}}
