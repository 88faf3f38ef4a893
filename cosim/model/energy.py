"""What a walk costs its actuators: each joint's electrical energy and peak current (from the FMU's
``power_out`` and ``current_out``, where its model reports them: the SMA joints) beside the
mechanical work it delivers.  Pure functions over a plant trace."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Mapping

import numpy as np

from .body import JOINTS

POWER, CURRENT = "power_out", "current_out"  # the SMA FMUs' outputs: W into the wires, A drawn


@dataclass(frozen=True)
class JointEnergy:
    electrical_J: float | None            # the drive's energy into the wires over the run
    electrical_J_per_step: float | None   # the same per step (one Tc of the run)
    peak_current_A: float | None
    mechanical_J: float | None            # positive work the actuator did on the joint, int max(tau omega, 0) dt
    mechanical_J_per_step: float | None

    def as_dict(self) -> dict:
        return asdict(self)


def _integral(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.trapezoid(y, t)) if len(t) > 1 else 0.0


def joint_energy(table: Mapping[str, np.ndarray], instances: Mapping[str, str], step_time: float) -> dict[str, JointEnergy]:
    """Per joint, from a plant trace (``time``, ``tau_<joint>``, ``<joint>_rate`` and the FMU
    outputs ``<instance>.power_out``, ``<instance>.current_out``); ``instances``: the FMU instance
    of each joint; ``step_time``: one step's duration (Tc).  A joint whose FMU reports no power has
    None for the electrical figures; an instance serving several joints is counted once, on the
    first of them."""
    t = np.asarray(table.get("time", ()), dtype=float)
    steps = (t[-1] - t[0]) / step_time if len(t) > 1 else 0.0
    per_step = (lambda e: e / steps if steps > 0 else None)
    seen: set[str] = set()
    out = {}
    for joint in JOINTS:
        power, current = table.get(f"{instances[joint]}.{POWER}"), table.get(f"{instances[joint]}.{CURRENT}")
        electrical = peak = None
        if power is not None and len(t) and instances[joint] not in seen:
            electrical = _integral(np.asarray(power, dtype=float), t)
            peak = float(np.max(current)) if current is not None and len(current) else None
            seen.add(instances[joint])
        tau, rate = table.get(f"tau_{joint}"), table.get(f"{joint}_rate")
        work = (_integral(np.maximum(np.asarray(tau) * np.asarray(rate), 0.0), t)
                if tau is not None and rate is not None and len(t) > 1 else None)
        out[joint] = JointEnergy(electrical_J=electrical,
                                 electrical_J_per_step=per_step(electrical) if electrical is not None else None,
                                 peak_current_A=peak, mechanical_J=work,
                                 mechanical_J_per_step=per_step(work) if work is not None else None)
    return out
