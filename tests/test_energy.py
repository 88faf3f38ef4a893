"""What a walk costs its actuators (cosim.model.energy), on synthetic traces with known integrals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.model.body import JOINTS
from cosim.model.energy import joint_energy

ROOT = Path(__file__).resolve().parents[1]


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


# ------------------------------------------------------------ the fast path's account

WALKER = ROOT / "scenarios" / "sma_walker.yaml"


def worm_pair(**top) -> dict[str, float]:
    """A small worm joint's start values (as tests/test_worm.py's pair): 8 wires of 100 um, 0.5 m,
    on a 2 mm drum, ratio 10, unpowered while on target."""
    start = {"N": 10.0, "theta0": 0.0, "phi0": 0.0, "sigma_idle": 0.0, "preview_time": 0.0, "K_p": 0.0, **top}
    for w in ("wire_a", "wire_b"):
        start.update({f"{w}.d": 100e-6, f"{w}.n": 8.0, f"{w}.l0": 0.5, f"{w}.r_p": 0.002, f"{w}.V_max": 20.0})
    return start


def test_the_fast_paths_worm_joint_draws_nothing_to_hold_and_pays_for_a_move():
    # zero input: on target, both wires unpowered; the self-locking worm holds the load, so the
    # standalone run draws exactly no power.  A move draws power and current, and the hold after
    # it none again once the gear is within its band
    from cosim.actuation.real import joint_run
    from cosim.actuation.spec import actuator_specs
    from cosim.scenario import load

    spec = actuator_specs(load(WALKER)["actuators"])["knee_r"]
    t = np.linspace(0.0, 6.0, 6001)
    k_t = float(spec.standalone.variables["K_t"].start)
    # the reference: the pose the load deflects the series spring to, with the gear where it starts
    held = joint_run(spec, worm_pair(), 0.02, t, np.full_like(t, -0.2 / k_t), np.full_like(t, 0.2), step=0.005,
                     warmup=1.0)
    assert held.power is not None and held.current is not None
    assert held.power.max() == 0.0 and held.current.max() == 0.0
    ramp = np.clip(t / 2.0, 0.0, 1.0) * 0.1  # 0.1 rad in 2 s, then held
    moved = joint_run(spec, worm_pair(), 0.02, t, ramp, np.zeros_like(t), step=0.005, warmup=1.0)
    assert moved.theta[-1] == pytest.approx(0.1, abs=0.005)
    assert np.trapezoid(moved.power, t) > 0 and moved.current.max() > 0
    assert moved.power[t > 5.0].max() == 0.0  # held again: the worm carries it unpowered
    assert np.all(moved.power >= 0) and np.all(moved.current >= 0)


def test_the_fast_path_reports_the_wires_energy_and_the_plants_own_account():
    # the fast path's real stage fills the surface's energy columns from the standalone siblings'
    # power, through the same model.energy as the plant: positive for the SMA walker's joints,
    # NaN for the paper's delay, whose FMU has no wires
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.scenario import load

    walker = load(WALKER)
    result = evaluate_candidate(absolute_fmus(walker.data), walker.source, 0.03, 0.01)
    # the real stage ran to its verdict (the wires' energy is its, whatever the verdict says)
    assert result.status.value in ("stable", "unstable_real") and np.isfinite(result.margin_real_m), result.reason
    for j in JOINTS:
        assert result.energy_J_per_step[j] > 0 and result.peak_current_A[j] > 0, j
        assert result.work_J_per_step[j] >= 0
    # mirror: the two legs walk the same pattern half a cycle apart, so their wires cost alike
    for joint in ("hip", "knee", "ankle"):
        right, left = result.energy_J_per_step[f"{joint}_r"], result.energy_J_per_step[f"{joint}_l"]
        assert right == pytest.approx(left, rel=0.1), joint
    delay = load(ROOT / "scenarios" / "paper_delay.yaml", ["gait.cycle_time=12"])
    other = evaluate_candidate(absolute_fmus(delay.data), delay.source, 0.03, 0.01)
    assert all(np.isnan(other.energy_J_per_step[j]) for j in JOINTS)
