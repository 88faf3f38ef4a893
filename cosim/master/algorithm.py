"""The co-simulation master: the PyBullet biped and a drive (the actuator FMUs, or ideal
tracking) in lockstep.

Like libcosim, the master separates the *algorithm* that steps the simulators (here) from the
*observers* that record (``observers.py``, through a read-only view) and the *manipulators*
that override (``drives.WarmupFixture``).  The algorithm: a fixed physics step h; before each
step the drive gives the plant its command (``drives.py``: multi-rate FMU exchange, or position
targets); after it every observer sees the state.  A fall ends the run cleanly (its reason and
time); an FMU error ends it with the FMU's own message.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from ..fmi.instance import FmuRunError
from ..plant.biped import BipedPlant
from .drives import FmuDrive, IdealTracking, WarmupFixture
from .observers import Observer, RunView
from .reference import Reference


class RunStatus(str, Enum):
    OK = "ok"
    FALLEN = "fallen"
    FMU_ERROR = "fmu error"


@dataclass(frozen=True)
class RunResult:
    status: RunStatus
    time: float        # simulated time reached, s
    steps: int
    reason: str = ""   # why a run did not complete (the fall, the FMU's message)

    @property
    def completed(self) -> bool:
        return self.status is RunStatus.OK

    @property
    def fallen(self) -> bool:
        return self.status is RunStatus.FALLEN

    def describe(self) -> str:
        """"ok", "fallen: <reason>" or "fmu error: <message>"."""
        return self.status.value + (f": {self.reason}" if self.reason else "")

    def explain(self) -> str:
        """"fallen at t = 1.234 s: <reason>": the walk's time (from the end of the warm-up)
        ahead of the reason, whose FMU message may name the FMU's own time, which counts the
        warm-up."""
        return f"{self.status.value} at t = {self.time:.3f} s" + (f": {self.reason}" if self.reason else "")


class Master:
    def __init__(self, plant: BipedPlant, reference: Reference, drive: FmuDrive | IdealTracking,
                 observers: list[Observer] | None = None, manipulators: list[WarmupFixture] | None = None):
        self.plant = plant
        self.reference = reference
        self.drive = drive
        self.observers = observers or []
        self.manipulators = manipulators or []
        self.view = RunView(plant, reference, drive.torque, drive.actuators)

    def run(self, steps: int | None = None) -> RunResult:
        ref, plant, drive = self.reference, self.plant, self.drive
        steps = len(ref.time) - 1 if steps is None else steps
        h = plant.settings.time_step
        state = plant.reset(ref.q[0], ref.qd[0], ref.base[0], ref.base_rate[0])
        try:
            drive.reset(h)
            for m in self.manipulators:
                m.apply(drive)
            for o in self.observers:
                o.start(self.view)
            for o in self.observers:
                o.observe(0, state, self.view)
            for k in range(steps):
                c = drive.command(k, state)
                state = plant.step(torque=c.torque, position=c.position, velocity=c.velocity, linear=c.linear)
                for o in self.observers:
                    o.observe(k + 1, state, self.view)
                if state.fallen:
                    return self._finish(RunResult(RunStatus.FALLEN, state.time, k + 1, state.fall_reason))
        except FmuRunError as exc:
            return self._finish(RunResult(RunStatus.FMU_ERROR, plant.time, int(round(plant.time / h)), str(exc)))
        return self._finish(RunResult(RunStatus.OK, state.time, steps))

    def _finish(self, result: RunResult) -> RunResult:
        for o in self.observers:
            o.finish(self.view)
        return result

    def close(self) -> None:
        self.drive.close()
        self.plant.close()
