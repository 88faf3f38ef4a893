"""``cosim bench`` measures what it says (no timing is asserted: speed goals are benchmarks)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.commands.bench import lockstep_overhead, realtime_factor

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("scenario", ["paper.yaml", "paper_dc.yaml"])
def test_the_lockstep_benchmark_replays_exactly_what_the_co_simulation_did(scenario):
    """The overhead's denominator is PyBullet replaying the torques the joints received and the
    FMUs replaying their inputs at the scenario's communication points, alone and in turn: each replayed robot must
    end where the co-simulation left it, to the bit, with the scenario's own steps (paper.yaml:
    PyBullet at 0.25 ms, the FMUs every 1 ms, implicit; paper_dc.yaml: both 0.25 ms, explicit)."""
    r = lockstep_overhead(ROOT / "scenarios" / scenario, 400)
    assert r.steps == 400
    assert r.replay_drift == 0.0
    assert r.cosim_s > 0 and r.pybullet_alone_s > 0 and r.fmus_alone_s > 0 and r.replays_in_turn_s > 0


def test_the_real_time_factor_runs_the_whole_pattern():
    """At a 0.25 ms physics step the pattern is four times as many steps as its 1 kHz samples;
    the benchmark runs them all (it once ran a quarter of the walk)."""
    r = realtime_factor(ROOT / "scenarios" / "paper_dc.yaml")
    assert r.simulated_s == pytest.approx(12.6, abs=1e-6)  # the whole walk from rest: 3 steps, 0.6 s, a 3 s ramp
