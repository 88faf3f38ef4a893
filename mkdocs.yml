# The documentation site: `mkdocs build --strict` (part of the test command) or `mkdocs serve`.
# Plain MkDocs and its built-in theme: nothing to install beyond mkdocs itself, and it builds offline.
site_name: cosim
site_description: Stable walking patterns for bipeds driven by slow (SMA) actuators
docs_dir: docs
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - The judges: judges.md
  - Using cosim: usage.md
  - Actuators and their FMUs: actuators.md
  - The FMUs:
      - fmus/index.md
      - SMAJointActuator: fmus/SMAJointActuator.md
      - SMAJointStandalone: fmus/SMAJointStandalone.md
      - SMAWormJoint: fmus/SMAWormJoint.md
      - SMAWormStandalone: fmus/SMAWormStandalone.md
      - FirstOrderLagJoint: fmus/FirstOrderLagJoint.md
      - FirstOrderLagStandalone: fmus/FirstOrderLagStandalone.md
      - TransportDelayJoint: fmus/TransportDelayJoint.md
      - TransportDelayStandalone: fmus/TransportDelayStandalone.md
      - DCMotorJoint: fmus/DCMotorJoint.md
      - DCMotorLeg: fmus/DCMotorLeg.md
  - The SMA joints: sma_joints.md
  - The co-simulation: cosimulation.md
  - The filter: filter.md
  - cosim design: design.md
  - Decisions and errata: decisions.md
  - Reference:
      - Scenario keys: reference/scenario.md
      - Output columns and units: reference/columns.md
  - Results:
      - The paper's best under each convention: results/paper_verdicts.md
      - The judges against each other: results/agreement.md
      - How far a lagging joint gives under its load: results/joint_give.md
      - The DC motors' rock back at lift-off: results/dc_rock_back.md
      - The two SMA joints: results/sma_joints.md
      - The speed limit of each actuator model: results/speed_limits.md
      - The fastest walk of each actuator model: results/design.md
      - The design search against the grid: results/design_vs_grid.md
      - Speed benchmarks: results/benchmarks.md
      - Measured with the paper's conventions: history.md
  - Notes:
      - The co-simulation's measurements: notes/cosimulation-measurements.md
      - Benchmarks and the test suite: notes/benchmarks.md
      - The actuators' measurements: notes/actuators-measurements.md
      - The judges' measurements: notes/judges-measurements.md
  - Development: development.md
