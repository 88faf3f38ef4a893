"""``cosim bench``: speed ratios of the co-simulation, measured in one run (printed, never asserted).

1. Lockstep overhead: wall time of the co-simulation over the sum of the wall times of PyBullet
   stepping the same steps alone (replaying the torques) and of the FMUs stepping the same steps
   alone (replaying their inputs); the closer to 1, the less the lockstep costs.  Beside it, the
   two replays interleaved step by step as the master interleaves them (the same calls, none of
   the master's logic): the co-simulation over that is the master's own share, apart from what
   running PyBullet and the FMUs in turn costs either.
2. Our master stepping one actuator FMU against ``fmpy.simulate_fmu`` and libcosimpy on the same
   FMU and the same number of steps.  Goal: not slower than simulate_fmu, several times faster
   than libcosimpy.
3. Simulated seconds per wall second of the paper scenario's co-simulation.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..actuation.spec import actuator_specs
from ..fmi.batch import InstanceBatch
from ..fmi.bundled import bundled_fmu
from ..fmi.fmu import open_fmu
from ..fmi.instance import FmuInstance
from ..master.algorithm import Master
from ..master.drives import FmuDrive
from ..master.observers import Observer
from ..master.reference import Reference
from ..master.runs import plant_settings
from ..master.wiring import build_actuators, communication_ratio
from ..model.setup import pattern_of, setup
from ..plant.biped import BipedPlant
from ..scenario import load


REPEATS = 5  # interleaved repeats, best of each: the machine is shared


@dataclass(frozen=True)
class LockstepOverhead:
    """Wall times (s) of the best of the repeats: the co-simulation, PyBullet and the FMUs each
    alone, and the two replays in turn; the largest distance (m) of a replayed robot from where
    the co-simulation left it (0: the replays did what the co-simulation did)."""

    steps: int
    cosim_s: float
    pybullet_alone_s: float
    fmus_alone_s: float
    replays_in_turn_s: float
    replay_drift: float

    @property
    def ratio(self) -> float:
        """The lockstep overhead: the co-simulation over PyBullet and the FMUs alone."""
        return self.cosim_s / (self.pybullet_alone_s + self.fmus_alone_s)

    @property
    def master_ratio(self) -> float:
        """The master's own share: the co-simulation over the same calls in turn without it."""
        return self.cosim_s / self.replays_in_turn_s


@dataclass(frozen=True)
class OneFmu:
    """Wall times (s) of one FMU through ``steps`` steps: our master, ``fmpy.simulate_fmu`` and
    libcosimpy (None where it is not installed)."""

    steps: int
    ours_s: float
    simulate_fmu_s: float
    libcosim_s: float | None


@dataclass(frozen=True)
class RealtimeFactor:
    simulated_s: float
    wall_s: float

    @property
    def factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.simulated_s / self.wall_s


class _Capture(Observer):
    """Records what each part saw, to replay the parts alone: the torques the joints received at
    every physics step, the FMUs' inputs at every communication point (every ``ratio`` steps)."""

    def __init__(self, ratio: int):
        self.ratio = ratio
        self.torques, self.inputs = [], []

    def observe(self, step, state, view):
        if step:
            # what the joints received (with the implicit coupling, not the FMUs' tau0): replayed,
            # it puts PyBullet through the same motion, contacts and all
            self.torques.append(state.applied_torque.copy())
            if (step - 1) % self.ratio == 0:  # the exchange before physics step step - 1
                self.inputs.append([values.copy() for values in view.actuator_inputs])


class _Clock(Observer):
    """The wall time of the stepping: from the loop's start, after the plant's and the drive's
    resets (the pose, the FMUs' reset and initialisation: 4-9 ms, once per run), to its end, as the
    replays are timed (its own call at every step costs about 0.1 us of it)."""

    wall = 0.0

    def start(self, view):
        self._started = time.perf_counter()

    def finish(self, view):
        self.wall = time.perf_counter() - self._started


def _cosim(s, pattern, work: Path, steps: int, capture: Observer | None):
    """The scenario's co-simulation of ``steps`` physics steps; its wall time is the stepping's."""
    settings = replace(plant_settings(s.scenario), fall_pitch=np.inf, fall_hip_fraction=-np.inf)  # run every step
    reference = Reference.from_pattern(pattern, settings.time_step)
    plant = BipedPlant(s.body, settings, work / "biped.urdf")
    drive = FmuDrive(reference, build_actuators(actuator_specs(s.scenario["actuators"])), _ratio(s),
                     coupling=s.scenario["plant"]["coupling"])
    clock = _Clock()
    master = Master(plant, reference, drive, [clock] + ([capture] if capture else []))
    result = master.run(steps)
    return master, plant, reference, result, clock.wall


def _ratio(s) -> int:
    """Physics steps per communication step, as the scenario sets them."""
    return communication_ratio(s.scenario["plant"]["time_step"], s.scenario["plant"]["communication_step"])


def _steps(s, pattern) -> int:
    """The pattern's physics steps."""
    return int(round(pattern.time[-1] / s.scenario["plant"]["time_step"]))


def lockstep_overhead(scenario_path: Path, steps: int, overrides: list[str] = (),
                      repeats: int = REPEATS) -> LockstepOverhead:
    """``steps`` physics steps (at most the pattern's) of the scenario's co-simulation, with its
    physics and communication steps and its coupling, against PyBullet and the FMUs alone."""
    s = setup(load(scenario_path, list(overrides)))
    pattern = pattern_of(s, s.scenario.xed, s.scenario.xsd)
    steps = min(steps, _steps(s, pattern))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        capture = _Capture(_ratio(s))
        master, plant, reference, _, _ = _cosim(s, pattern, work, steps, capture)
        end_base = plant.observe().base.copy()  # where the co-simulation left the robot
        h = plant.settings.time_step * capture.ratio  # the communication step
        master.close()
        cosim_walls, plant_walls, fmu_walls, turn_walls = [], [], [], []
        drift = 0.0  # the largest distance of a replayed robot from the co-simulation's, at the end
        for _ in range(repeats):
            master, plant, reference, _, wall = _cosim(s, pattern, work, steps, None)
            cosim_walls.append(wall)
            # PyBullet alone, replaying the torques
            plant.reset(reference.q[0], reference.qd[0], reference.base[0], reference.base_rate[0])
            start = time.perf_counter()
            for tau in capture.torques:
                state = plant.step(torque=tau)
            plant_walls.append(time.perf_counter() - start)
            drift = max(drift, float(np.max(np.abs(state.base - end_base))))
            # the FMUs alone, replaying their inputs at the communication points, the calls made
            # as the master makes them (batched from C where it batches)
            fmu_walls.append(_fmus_alone(master.drive, capture.inputs, h))
            wall, state = _in_turn(master.drive, plant, reference, capture, h)
            turn_walls.append(wall)
            drift = max(drift, float(np.max(np.abs(state.base - end_base))))
            master.close()
    return LockstepOverhead(steps, min(cosim_walls), min(plant_walls), min(fmu_walls), min(turn_walls), drift)


def _fmu_replay(drive: FmuDrive, inputs: list[list[np.ndarray]], h: float):
    """The drive's instances, reset, and a function that replays communication point k of the
    captured ``inputs``: each instance's inputs set, outputs read, one step (no derivatives: those
    are the coupling's), the calls made as the master makes them (batched from C where it batches,
    each point's inputs copied in by the batch, as the master's rows are)."""
    instances = [a.instance for a in drive.actuators]
    for inst in instances:
        inst.reset(0.0)
    plan = _replay_plan(instances)
    batched = InstanceBatch.for_instances(instances, *plan) if drive.batched else None
    if batched is not None:
        rows = [np.concatenate(values) for values in inputs]  # (made before any timing)
        return lambda k: batched.exchange(h, False, (rows[k],))

    def each(k: int) -> None:
        for inst, v in zip(instances, inputs[k]):
            inst.input_values[:] = v
            inst.set_inputs()
            inst.outputs()
            inst.step(h, push_inputs=False)
    return each


def _fmus_alone(drive: FmuDrive, inputs: list[list[np.ndarray]], h: float) -> float:
    """Wall time of the drive's instances stepping alone through the captured ``inputs``."""
    replay = _fmu_replay(drive, inputs, h)
    start = time.perf_counter()
    for k in range(len(inputs)):
        replay(k)
    return time.perf_counter() - start


def _in_turn(drive: FmuDrive, plant: BipedPlant, reference: Reference, capture: _Capture,
             h: float) -> tuple[float, object]:
    """Wall time of the two replays interleaved as the master runs them: at a communication point
    the FMUs' captured inputs (as ``_fmus_alone``), then every physics step PyBullet's captured
    torque; and the plant's last state (it must end where the co-simulation left the robot)."""
    replay = _fmu_replay(drive, capture.inputs, h)
    state = plant.reset(reference.q[0], reference.qd[0], reference.base[0], reference.base_rate[0])
    start = time.perf_counter()
    ratio = capture.ratio
    for k, tau in enumerate(capture.torques):
        if k % ratio == 0:
            replay(k // ratio)
        state = plant.step(torque=tau)
    return time.perf_counter() - start, state


def _replay_plan(instances: list[FmuInstance]):
    """A batch's wiring that reads every instance's inputs, in order, from one flat table."""
    sizes = [len(i.input_vars) for i in instances]
    offsets = np.cumsum([0] + sizes)
    table = np.zeros(offsets[-1])
    sources = [np.arange(a, b) for a, b in zip(offsets[:-1], offsets[1:])]
    # no joints: the replay reads the outputs but drives no torque
    return sources, [[] for _ in instances], table, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)


def one_fmu(path: Path, steps: int) -> OneFmu:
    """Our FmuInstance, fmpy.simulate_fmu and libcosimpy stepping one FMU ``steps`` times at 1 ms."""
    import fmpy

    h = 1e-3
    inst = FmuInstance(open_fmu(path), "bench", ["theta_ref"], ["tau"])
    inst.reset()
    start = time.perf_counter()
    for _ in range(steps):
        inst.input_values[0] = 0.1
        inst.set_inputs()
        inst.outputs()
        inst.step(h, push_inputs=False)
    ours = time.perf_counter() - start
    inst.close()
    start = time.perf_counter()
    fmpy.simulate_fmu(str(path), stop_time=steps * h, step_size=h, output_interval=h, output=["tau"],
                      start_values={"theta_ref": 0.1})
    fmpy_wall = time.perf_counter() - start
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave

        log_output_level(CosimLogLevel.ERROR)
        execution = CosimExecution.from_step_size(step_size=int(h * 1e9))
        index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(path), instance_name="bench"))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer=observer)
        start = time.perf_counter()
        execution.simulate_until(target_time=int(round(steps * h * 1e9)))
        libcosim = time.perf_counter() - start
        del index
    except ImportError:
        libcosim = None
    return OneFmu(steps, ours, fmpy_wall, libcosim)


def realtime_factor(scenario_path: Path) -> RealtimeFactor:
    """Simulated seconds per wall second of the paper scenario's co-simulation (as configured)."""
    s = setup(load(scenario_path))
    pattern = pattern_of(s, s.scenario.xed, s.scenario.xsd)
    with tempfile.TemporaryDirectory() as tmp:
        master, plant, reference, result, wall = _cosim(s, pattern, Path(tmp), _steps(s, pattern), None)
        master.close()
    return RealtimeFactor(result.time, wall)


def main(scenario_path: Path, steps: int) -> None:
    lock = lockstep_overhead(scenario_path, steps)
    print(f"lockstep overhead over {lock.steps} steps: co-simulation {lock.cosim_s:.3f} s / (PyBullet alone "
          f"{lock.pybullet_alone_s:.3f} s + 6 FMUs alone {lock.fmus_alone_s:.3f} s) = ratio {lock.ratio:.3f} "
          f"(goal <= 1.10); the two replays in turn {lock.replays_in_turn_s:.3f} s, the master's own share "
          f"{lock.master_ratio:.3f}")
    fmu = bundled_fmu("SMAJointActuator.fmu")  # the project's own, in a checkout or an installed package
    one = one_fmu(fmu, steps)
    line = (f"one FMU ({fmu}), {one.steps} steps: our master {one.ours_s:.3f} s, fmpy.simulate_fmu "
            f"{one.simulate_fmu_s:.3f} s (ratio {one.simulate_fmu_s / one.ours_s:.2f}x ours)")
    if one.libcosim_s is not None:
        line += f", libcosimpy {one.libcosim_s:.3f} s (ratio {one.libcosim_s / one.ours_s:.2f}x ours)"
    else:
        line += ", libcosimpy not installed (pip install -e '.[test]')"
    print(line)
    rt = realtime_factor(scenario_path)
    print(f"{scenario_path}: {rt.simulated_s:.2f} simulated s in {rt.wall_s:.2f} wall s = "
          f"{rt.factor:.2f} simulated s per wall s")
