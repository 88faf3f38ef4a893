"""The pattern's joint angles and rates, sampled on the physics grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.body import JOINTS


@dataclass(frozen=True)
class Reference:
    time: np.ndarray       # (n,)
    q: np.ndarray          # (n, 6) in JOINTS order
    qd: np.ndarray         # (n, 6)
    base: np.ndarray       # (n, 3) hip x, hip y, trunk pitch
    base_rate: np.ndarray  # (n, 3)
    tau: np.ndarray | None = None  # (n, 6): the joint torques the pattern needs, if known

    @classmethod
    def from_pattern(cls, pattern, time_step: float, torques: dict[str, np.ndarray] | None = None) -> "Reference":
        """``torques``: the ideal-tracking table (time, ``tau_<joint>``), averaged over 50 ms as
        the sizing does (a wire cannot follow contact spikes) and resampled on the physics grid."""
        t_pattern = pattern.time
        steps = int(round(t_pattern[-1] / time_step))
        t = np.arange(steps + 1) * time_step
        cols = pattern.columns
        q = np.stack([np.interp(t, t_pattern, cols[j]) for j in JOINTS], axis=1)
        base = np.stack([np.interp(t, t_pattern, cols["hip_x"]), np.interp(t, t_pattern, cols["hip_y"]),
                         np.zeros_like(t)], axis=1)
        tau = None
        if torques is not None:
            from ..actuation.sizing import sustained_torque

            dt = float(torques["time"][1] - torques["time"][0])
            tau = np.stack([np.interp(t, torques["time"], sustained_torque(torques[f"tau_{j}"], dt, settle=0.0))
                            for j in JOINTS], axis=1)
        return cls(time=t, q=q, qd=np.gradient(q, time_step, axis=0), base=base,
                   base_rate=np.gradient(base, time_step, axis=0), tau=tau)

    def standing_first(self, seconds: float) -> "Reference":
        """The same reference with the start pose held, at rest, for ``seconds`` before the pattern
        begins (its torque the start's): the robot stands on its own, the drives' feedback settling
        it, then walks (``benchmarks/standing.py``)."""
        h = float(self.time[1] - self.time[0])
        n = int(round(seconds / h))

        def held(a: np.ndarray) -> np.ndarray:
            return np.concatenate([np.repeat(a[:1], n, axis=0), a])

        def still(a: np.ndarray) -> np.ndarray:
            return np.concatenate([np.zeros((n,) + a.shape[1:]), a])

        return Reference(time=np.arange(len(self.time) + n) * h, q=held(self.q), qd=still(self.qd),
                         base=held(self.base), base_rate=still(self.base_rate),
                         tau=None if self.tau is None else held(self.tau))
