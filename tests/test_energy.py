"""What a walk costs its actuators (cosim.model.energy), on synthetic traces with known integrals."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.model.body import JOINTS
from cosim.model.energy import joint_energy


def trace(duration=6.0, n=6001, power=None, current=None, tau=None, rate=None, instances=None):
    t = np.linspace(0.0, duration, n)
    table = {"time": t}
    for j in JOINTS:
        table[f"tau_{j}"] = tau(t) if tau else np.zeros_like(t)
        table[f"{j}_rate"] = rate(t) if rate else np.zeros_like(t)
    for name in set((instances or {j: j for j in JOINTS}).values()):
        if power is not None:
            table[f"{name}.power_out"] = power(t)
        if current is not None:
            table[f"{name}.current_out"] = current(t)
    return table


def test_constant_power_gives_power_times_time_and_per_step_power_times_tc():
    table = trace(power=lambda t: np.full_like(t, 12.5), current=lambda t: 0.5 + 0.1 * np.sin(t))
    e = joint_energy(table, {j: j for j in JOINTS}, step_time=3.0)
    for j in JOINTS:
        assert e[j].electrical_J == pytest.approx(75.0)
        assert e[j].electrical_J_per_step == pytest.approx(37.5)  # two steps of 3 s in 6 s
        assert e[j].peak_current_A == pytest.approx(0.6, abs=1e-6)


def test_mechanical_work_counts_only_the_positive_power():
    # tau = sin, omega = 1: positive work over (0, pi) is 2, the negative half is left out
    table = trace(duration=2 * np.pi, n=20001, tau=np.sin, rate=lambda t: np.ones_like(t))
    e = joint_energy(table, {j: j for j in JOINTS}, step_time=np.pi)
    assert e["knee_r"].mechanical_J == pytest.approx(2.0, rel=1e-6)
    assert e["knee_r"].mechanical_J_per_step == pytest.approx(1.0, rel=1e-6)
    assert e["knee_r"].electrical_J is None  # no power_out: an FMU that does not report it


def test_a_shared_instance_is_counted_once_and_an_empty_trace_has_no_figures():
    shared = {j: "leg_r" if j.endswith("_r") else "leg_l" for j in JOINTS}
    table = trace(power=lambda t: np.full_like(t, 2.0), instances=shared)
    e = joint_energy(table, shared, step_time=6.0)
    assert sum(e[j].electrical_J or 0.0 for j in JOINTS) == pytest.approx(24.0)  # two instances x 2 W x 6 s
    empty = joint_energy({"time": np.zeros(0)}, {j: j for j in JOINTS}, step_time=1.0)
    assert all(v.electrical_J is None and v.mechanical_J is None for v in empty.values())
