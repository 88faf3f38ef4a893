"""Small helpers the tests share (imported as ``from helpers import ...``, as ``sma_reference``)."""

from __future__ import annotations

import numpy as np

from cosim.model.body import JOINTS

# The paper's own conventions: its heel-to-toe support polygon and its mid-stride start.  Under
# the defaults ("touching", a walk from rest) no candidate of the paper's rolling-foot gait at
# Tc = 3 s is stable in its plan and its best pattern falls in ideal tracking, so tests of the
# stages after the plan (torques, sizing, actuators, isolation, the coupling, speed-ups) take the
# paper's conventions to reach them with the paper's pattern.
PAPERS_RULE = "evaluation.support_polygon=feet"
MID_STRIDE = "gait.start=mid_stride"
PAPERS = [PAPERS_RULE, MID_STRIDE]
PAPERS_SET = ["--set", PAPERS_RULE, "--set", MID_STRIDE]
# The paper's delay as its idealisation, a joint that is exactly the delayed reference (its
# standalone FMU on every joint): tests of what the filter does with a stable candidate take it on
# the paper's gait, where it has one at Tc = 8 s, (xed, xsd) = (2.5, 0) cm, 9.4 mm inside.  The
# delay's own FMU, its position loop damped only by its K_d as in the plant, finds none up to 12 s.
DELAY_IDEAL = [f"actuators.{j}.standalone_fmu=fmus/TransportDelayStandalone.fmu" for j in JOINTS]
DELAY_IDEAL_SET = [a for s in DELAY_IDEAL for a in ("--set", s)]


def first_samples(pattern, n: int):
    """The pattern's first ``n`` samples (a short run of its start)."""
    return type(pattern)(time=pattern.time[:n], columns={k: v[:n] for k, v in pattern.columns.items()},
                         contact={k: v[:n] for k, v in pattern.contact.items()})


# a DC-motor walk the full co-simulation walks with a margin (the agreement matrix: flat feet from
# rest, Tc 3 s, 6 cm steps, 20 % double support, (xed, xsd) = (1.5, 0) cm; 6 mm in the plant).  The
# paper's own gait (rolling feet from mid-stride at Tc 3 s) stands on a knife's edge there: its
# ideal tracking falls or walks by a change of the feet's contact of 0.78 mm (docs/judges.md)
# the paper's robot on a gait its ideal tracking walks with a margin (the same, on paper.yaml's 3 s
# cycle and 20 % double support): flat feet from rest, 6 cm steps, at (xed, xsd) = (1.5, 0) cm
FROM_REST = ["gait.feet=flat", "gait.step_length=0.06", "gait.cycles=2.5"]
FROM_REST_XED, FROM_REST_XSD = 0.015, 0.0
DC_WALK = ["gait.cycle_time=3", "gait.step_length=0.06", "gait.double_support_fraction=0.2", "gait.feet=flat",
           "gait.cycles=2", "control.xed=0.015", "control.xsd=0.0"]


def dc_walk(tmp_path, seconds: float | None = None, gait: list[str] | None = None, **plant):
    """paper_dc.yaml's DC motors (K_p 50 N·m/rad) walking ``gait`` (``DC_WALK`` by default) at
    PyBullet's 0.25 ms step with the plant settings ``plant`` (the scenario's where not given), over
    the whole pattern or its first ``seconds``; returns the run and the pattern."""
    from pathlib import Path

    from cosim.actuation.spec import actuator_specs
    from cosim.master.runs import simulate_pattern
    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    scenario = load(Path(__file__).resolve().parents[1] / "scenarios" / "paper_dc.yaml",
                    [f"plant.{k}={v}" for k, v in plant.items()] + (DC_WALK if gait is None else gait))
    s = setup(scenario)
    pattern = pattern_of(s, s.scenario.xed, s.scenario.xsd)
    if seconds is not None:
        pattern = first_samples(pattern, int(round(seconds * 1000)) + 1)  # the 1 kHz pattern's first samples
    run = simulate_pattern(s, pattern, actuator_specs(s.scenario["actuators"]), time_step=2.5e-4, output_every=4,
                           work=tmp_path, warmup=0.0, communication_step=s.scenario["plant"]["communication_step"])
    return run, pattern


def share_above(t: np.ndarray, x: np.ndarray, hz: float = 10.0) -> float:
    """The share of ``x``'s variance above ``hz`` (its linear trend removed, Hann-windowed
    spectrum, the zero-frequency bin left out): a numerical oscillation shows here."""
    x = x - np.polyval(np.polyfit(t, x, 1), t)
    power = np.abs(np.fft.rfft(x * np.hanning(len(x)))) ** 2
    f = np.fft.rfftfreq(len(x), t[1] - t[0])
    return float(power[f > hz].sum() / power[1:].sum())
