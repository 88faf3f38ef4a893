# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# Flat-footed walking for slow actuators: the paper's robot and delay actuators, feet kept flat.
# The feet land and lift off flat (gait.feet: flat, no roll over toe or heel) on short steps at a
# slow cycle: the gait family that suits actuators of about a second's response.  The verdict at
# this cycle time is whatever `cosim run` measures (docs: the filter and its judges).
name: flat
robot:
  height: 0.40        # m
  mass: 1.0           # kg
gait:
  cycle_time: 6.0     # s, Tc
  step_length: 0.06   # m, Ds
  double_support_fraction: 0.2
  feet: flat
  cycles: 2.5         # steps of Tc
  sample_rate: 1000   # Hz
  human:
    hip_height_min: 0.170   # m (as paper.yaml: the robot walks lower than a human)
    hip_height_max: 0.180   # m
control:
  xed: 0.01           # m
  xsd: 0.01           # m
actuation:
  max_voltage: 18.0   # V
filter:
  resolution: 0.01    # m: 4 x 4 candidates over (xed, xsd) in [0, Ds/2]
# The full co-simulation as in paper_delay.yaml: a stiff PD loop holds each joint at the delayed angle.
plant:
  time_step: 0.00025          # s
  communication_step: 0.00025 # s
actuators:
  hip_r: {fmu: fmus/TransportDelayJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  knee_r: {fmu: fmus/TransportDelayJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  ankle_r: {fmu: fmus/TransportDelayJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  hip_l: {fmu: fmus/TransportDelayJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  knee_l: {fmu: fmus/TransportDelayJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
  ankle_l: {fmu: fmus/TransportDelayJoint.fmu, parameters: {K_p: 50.0, K_d: 0.1}}
