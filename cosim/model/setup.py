"""From a scenario to a pattern: the first stages of the paper's flowchart (scenario -> body
model -> gait -> pattern)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import UserError
from ..scenario import Scenario
from .body import BodyModel, body_model
from .gait import HumanGait, scale_to_robot, winter_gait
from .kinematics import UnreachableError
from .motion import run_up
from .pattern import Pattern, generate_pattern
from .trajectory import GaitParameters, PatternError


@dataclass(frozen=True)
class Setup:
    """What a scenario fixes before (xed, xsd) are chosen."""

    scenario: Scenario
    body: BodyModel
    human: HumanGait
    gait: GaitParameters

    @property
    def run_up(self) -> float:
        """Where a real motion's margin starts to count (``motion.run_up`` of this gait and start)."""
        return run_up(self.gait, self.scenario["gait"]["start"])


def setup(scenario: Scenario) -> Setup:
    body = body_model(scenario["robot"]["height"], scenario["robot"]["mass"])
    human = winter_gait()
    g = scenario["gait"]
    overrides = dict(g["human"])
    if g["feet"] == "flat":  # no roll over the toe or the heel: the feet land and lift off flat
        for key in ("toe_off_angle", "heel_strike_angle"):
            if overrides.get(key):
                raise UserError(f"{scenario.source}: gait.human.{key} = {overrides[key]:g} rad contradicts "
                                "gait.feet = flat (its feet have no roll; leave it out, or set gait.feet: rolling)")
            overrides[key] = 0.0
    try:
        gait = scale_to_robot(human.normalised, body, g["cycle_time"], g["step_length"],
                              g["double_support_fraction"], g["swing_exponent"], overrides)
        gait.check()
    except PatternError as exc:
        raise UserError(f"{scenario.source}: gait: {exc}") from None
    _check_sampling(scenario, gait)
    return Setup(scenario, body, human, gait)


MIN_PHASE_SAMPLES = 3  # the fewest samples in which a phase has the second derivative Eq 6 needs


def _check_sampling(scenario: Scenario, gait: GaitParameters) -> None:
    """Every phase of a step (double support, swing to the ankle's apex, apex to heel strike) is
    sampled at least MIN_PHASE_SAMPLES times: the ZMP (Eq 6) differentiates the pattern twice."""
    rate = scenario["gait"]["sample_rate"]
    phases = {"double support Td": gait.double_support_time,
              "swing to the apex Tm - Td": gait.apex_time - gait.double_support_time,
              "apex to heel strike Tc - Tm": gait.cycle_time - gait.apex_time}
    name, seconds = min(phases.items(), key=lambda item: item[1])
    if seconds * rate < MIN_PHASE_SAMPLES:
        raise UserError(f"{scenario.source}: gait.sample_rate: {rate:g} Hz samples the step's shortest phase "
                        f"({name} = {seconds:.3g} s) fewer than {MIN_PHASE_SAMPLES} times; raise gait.sample_rate "
                        f"or gait.cycle_time" + (" or gait.double_support_fraction" if name.startswith("double") else ""))


def pattern_of(s: Setup, xed: float, xsd: float) -> Pattern:
    """The pattern of one candidate; an unreachable or impossible pattern raises PatternError."""
    g = s.scenario["gait"]
    return generate_pattern(s.body, s.gait, xed, xsd, g["cycles"], g["sample_rate"],
                            s.scenario["evaluation"]["support_polygon"], g["start"])


def requested_pattern(scenario: Scenario, xed: float | None = None, xsd: float | None = None):
    """Setup, pattern, xed and xsd of a command's candidate (the scenario's unless given);
    out-of-range or unreachable candidates are a UserError naming them."""
    s = setup(scenario)
    xed = scenario.xed if xed is None else xed
    xsd = scenario.xsd if xsd is None else xsd
    half = scenario["gait"]["step_length"] / 2
    for name, value in (("--xed", xed), ("--xsd", xsd)):
        if not 0 <= value <= half:
            raise UserError(f"{name} {value} m: must lie within [0, Ds/2 = {half:g} m]")
    try:
        pattern = pattern_of(s, xed, xsd)
    except (UnreachableError, PatternError) as exc:
        raise UserError(f"{scenario.source}: pattern (xed={xed}, xsd={xsd}): {exc}") from None
    return s, pattern, xed, xsd


