# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# The paper's case (Tarkesh Esfahani & Elahinia): a 0.40 m, 1 kg SMA-actuated biped.
name: paper
robot:
  height: 0.40        # m
  mass: 1.0           # kg
gait:
  cycle_time: 3.0     # s, Tc
  step_length: 0.12   # m, Ds
  double_support_fraction: 0.2
  cycles: 2.5         # steps of Tc
  sample_rate: 1000   # Hz
  human:
    # The paper's robot takes steps of 0.61 leg lengths; with a human's hip height
    # (0.93-1.0 leg lengths, measured on Winter's data) its legs could not reach the ground
    # for most (xed, xsd).  It walks lower: these are 0.79 and 0.84 leg lengths (+ Lan).
    hip_height_min: 0.170   # m
    hip_height_max: 0.180   # m
control:
  xed: 0.025          # m, the paper's best pattern
  xsd: 0.015          # m
actuation:
  max_voltage: 18.0   # V
# In the full co-simulation (`cosim simulate`, `cosim run --plant`): PyBullet's contact needs a
# 0.25 ms step (converged there: within 0.9 % of each joint's range of the 0.125 ms walk; at 1 ms
# the SMA walk leaves the 0.25 ms one after 0.15 s), and the implicit coupling lets the FMUs
# exchange every 1 ms (README, the co-simulation).
plant:
  time_step: 0.00025          # s
  communication_step: 0.001   # s
