# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# A larger, faster robot than the paper's, to check that nothing is tuned to one case:
# 0.8 m, 4 kg, 1.6 s steps of 0.20 m (0.51 leg lengths), 25 % double support, a sharper foot
# roll (p = 4), a 24 V drive.  Like the paper's robot it takes short steps for its legs, so it
# walks lower than a human (0.86 and 0.90 leg lengths above the ankle height).
name: child_size
robot:
  height: 0.80
  mass: 4.0
gait:
  cycle_time: 1.6
  step_length: 0.20
  double_support_fraction: 0.25
  cycles: 3
  swing_exponent: 4
  human:
    hip_height_min: 0.37
    hip_height_max: 0.385
control:
  xed: 0.05
  xsd: 0.025
actuation:
  max_voltage: 24.0
