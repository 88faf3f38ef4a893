# A small design study for the tests: the paper robot on DC motors, flat feet, one step from rest.
name: design_dc
robot: {height: 0.40, mass: 1.0}
gait:
  cycle_time: 3.0
  step_length: 0.06
  feet: flat
  cycles: 1
  human: {hip_height_min: 0.170, hip_height_max: 0.180}
plant: {time_step: 0.00025, communication_step: 0.00025}
actuators:
  hip_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0}}
  knee_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0}}
  ankle_r: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0}}
  hip_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0}}
  knee_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0}}
  ankle_l: {fmu: fmus/DCMotorJoint.fmu, parameters: {K_p: 50.0}}
design:
  seed: 3
  space:
    gait.cycle_time: {low: 2, high: 6}
    control.xed: {low: 0, high: 0.5, scale: gait.step_length}
    control.xsd: {low: 0, high: 0.5, scale: gait.step_length}
    gait.step_length: {low: 0.05, high: 0.07}
