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

    @classmethod
    def from_pattern(cls, pattern, time_step: float) -> "Reference":
        t_pattern = pattern.time
        steps = int(round(t_pattern[-1] / time_step))
        t = np.arange(steps + 1) * time_step
        cols = pattern.columns
        q = np.stack([np.interp(t, t_pattern, cols[j]) for j in JOINTS], axis=1)
        base = np.stack([np.interp(t, t_pattern, cols["hip_x"]), np.interp(t, t_pattern, cols["hip_y"]),
                         np.zeros_like(t)], axis=1)
        return cls(time=t, q=q, qd=np.gradient(q, time_step, axis=0), base=base,
                   base_rate=np.gradient(base, time_step, axis=0))
