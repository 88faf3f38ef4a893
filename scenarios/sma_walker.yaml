# yaml-language-server: $schema=../cosim/data/scenario.schema.json
# The paper's SMA biped on stiff SMA joints: each joint an antagonistic pair of Flexinol wires
# turning a self-locking worm gear, through a series spring (fmus/SMAWormJoint.fmu,
# modelica/SMAActuators.mo). The load cannot back-drive the worm, so the joint holds its pose
# with its wires cold; the wires only move it. Sized by the filter (actuation.sizing: auto) from
# the pattern's torques. A flat-footed, slow, short-step gait: the family the flat scenario
# walks with stiff actuators of about a second's response. The verdict is whatever
# `cosim simulate` / `cosim run` measure (docs: the SMA joints).
name: sma_walker
robot:
  height: 0.40        # m
  mass: 1.0           # kg
gait:
  cycle_time: 12.0    # s, Tc
  step_length: 0.06   # m, Ds
  double_support_fraction: 0.2
  feet: flat
  cycles: 2.5         # steps of Tc
  sample_rate: 1000   # Hz
  human:
    hip_height_min: 0.170   # m (as paper.yaml: the robot walks lower than a human)
    hip_height_max: 0.180   # m
control:
  xed: 0.03           # m (the best of `cosim run scenarios/sma_walker.yaml --plant`)
  xsd: 0.01           # m
actuation:
  # The worm turns N times the joint, so its 2 mm drum winds metres of wire: Eq 19's voltage
  # passes the paper's 18 V. 60 V is the extra-low-voltage limit (IEC 61140's ELV, DC).
  pulley_radius: 0.002    # m
  max_voltage: 60.0       # V
  overdrive: 2.0
  # Wires sized for, and driven to, at most 60 MPa (not Flexinol's rated 172): a wire pulling
  # against a load gives under a falling load by its elastic strain, and at 172 MPa that give
  # was a third of the stroke and the biped fell (docs: the SMA joints).
  max_stress: 60.0e6      # Pa
  max_wires: 400
filter:
  resolution: 0.01    # m: 4 x 4 candidates over (xed, xsd) in [0, Ds/2]
plant:
  time_step: 0.00025          # s
  communication_step: 0.00025 # s (as flat.yaml)
# Each joint's series spring turns a position error into torque; at the ankle, a torque past about
# m g times the foot's lever (0.44 N.m for this robot and its 4.5 cm toe) tips the foot, and the
# joints err by a few hundredths of a radian: so the ankles' springs are softer, 15 N.m/rad, where
# the FMU's default is 30 (docs/results/sma_joints.md).
actuators:
  hip_r: {fmu: fmus/SMAWormJoint.fmu}
  knee_r: {fmu: fmus/SMAWormJoint.fmu}
  ankle_r: {fmu: fmus/SMAWormJoint.fmu, parameters: {K_t: 15.0}}
  hip_l: {fmu: fmus/SMAWormJoint.fmu}
  knee_l: {fmu: fmus/SMAWormJoint.fmu}
  ankle_l: {fmu: fmus/SMAWormJoint.fmu, parameters: {K_t: 15.0}}
