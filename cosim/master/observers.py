"""Observers: they read a run through a read-only view and never change it (as libcosim's
observers do).  Each is called after every physics step with the step index and the plant's
state, and samples what it needs on the steps it records."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.body import JOINTS, SEGMENT_NAMES
from ..plant.biped import PlantState


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


class RunView:
    """What observers may see of a run: the reference, the torques held on the joints, each
    actuator's inputs and outputs (read-only views of the master's buffers, current at every
    call) and the plant's read-only queries."""

    def __init__(self, plant, reference, torque: np.ndarray, actuators):
        self.reference = reference
        self.torque = _read_only(torque)
        self.record_names = [n for a in actuators for n in a.record_names]
        self.actuator_outputs = [_read_only(a.instance.output_values) for a in actuators]
        self.actuator_inputs = [_read_only(a.instance.input_values) for a in actuators]
        self._plant = plant

    def contact(self):
        return self._plant.contact()

    def segment_coms(self) -> np.ndarray:
        return self._plant.segment_coms()

    def render(self, width: int, height: int, target_x: float) -> np.ndarray:
        return self._plant.render(width, height, target_x=target_x)


class Observer:
    def start(self, view: RunView) -> None: ...
    def observe(self, step: int, state: PlantState, view: RunView) -> None: ...
    def finish(self, view: RunView) -> None: ...


class TraceRecorder(Observer):
    """Every ``every``-th physics step, and the last one: reference, plant, torques, FMU outputs,
    contact."""

    SPILL_EVERY = 4

    def __init__(self, every: int, spill: Path | None = None):
        self.every = max(1, int(every))
        # a file the rows are also appended to as they come (every SPILL_EVERY rows), so that what
        # was recorded survives a crash of FMU code in this process (``cosim simulate``'s watcher)
        self.spill = spill
        self.rows: list[np.ndarray] = []
        self.names: list[str] = []
        self._spilled = 0

    def start(self, view):
        self.names = (["time"] + [f"{j}_ref" for j in JOINTS] + list(JOINTS) + [f"{j}_rate" for j in JOINTS]
                      + [f"tau_{j}" for j in JOINTS] + ["base_x", "base_y", "trunk_pitch"] + view.record_names
                      + ["contact_r_fx", "contact_r_fy", "contact_l_fx", "contact_l_fy", "zmp_cop_x"]
                      + ["contact_r_xmin", "contact_r_xmax", "contact_l_xmin", "contact_l_xmax"]
                      + [f"{s}_{c}" for s in SEGMENT_NAMES for c in ("x", "y")]  # BipedPlant.segment_coms order
                      + ["fallen"])

    def observe(self, step, state, view):
        if step % self.every and not state.fallen:  # the fall itself is always in the trace
            return
        forces, cop, extent = view.contact()
        row = np.concatenate([[state.time], view.reference.q[step], state.q, state.qd, state.applied_torque,
                              state.base, *view.actuator_outputs, forces.ravel(), [cop], extent.ravel(), view.segment_coms().ravel(),
                              [1.0 if state.fallen else 0.0]])
        self.rows.append(row)
        if self.spill is not None and (len(self.rows) - self._spilled >= self.SPILL_EVERY or state.fallen):
            self._spill()

    def _spill(self) -> None:
        with open(self.spill, "a") as f:
            if self._spilled == 0:
                f.write(",".join(self.names) + "\n")
            np.savetxt(f, np.array(self.rows[self._spilled:]), delimiter=",", fmt="%.10g")
        self._spilled = len(self.rows)

    def table(self) -> dict[str, np.ndarray]:
        """The trace by column; a run that failed before its walk began (in the warm-up, say) has
        an empty one with at least a time column."""
        if not self.names:
            return {"time": np.zeros(0)}
        data = np.array(self.rows) if self.rows else np.zeros((0, len(self.names)))
        return {name: data[:, i] for i, name in enumerate(self.names)}


class TorqueRecorder(Observer):
    """The joint torques of every physics step (all the filter needs of an ideal-tracking run)."""

    def __init__(self):
        self.rows: list[np.ndarray] = []

    def observe(self, step, state, view):
        self.rows.append(state.applied_torque)

    def torques(self) -> np.ndarray:
        return np.array(self.rows)


class FrameRecorder(Observer):
    """Off-screen frames of the walk for an animated GIF."""

    def __init__(self, every: int, width: int = 400, height: int = 260):
        self.every, self.width, self.height = max(1, int(every)), width, height
        self.frames: list[np.ndarray] = []

    def observe(self, step, state, view):
        if step % self.every == 0:
            self.frames.append(view.render(self.width, self.height, target_x=float(state.base[0])))
