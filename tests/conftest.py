import pytest

from cosim.model.body import body_model
from cosim.model.gait import scale_to_robot, winter_gait


@pytest.fixture(scope="session")
def paper_body():
    return body_model(0.40, 1.0)


@pytest.fixture(scope="session")
def paper_gait(paper_body):
    return scale_to_robot(winter_gait().normalised, paper_body, 3.0, 0.12, 0.2, 3.0,
                          {"hip_height_min": 0.17, "hip_height_max": 0.18})


@pytest.fixture(scope="module")
def paper():
    """The paper scenario's setup and its pattern (the paper's best xed, xsd) with the paper's own
    conventions (its support polygon and mid-stride start: helpers.PAPERS)."""
    from pathlib import Path

    from helpers import PAPERS

    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    s = setup(load(Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml", PAPERS))
    return s, pattern_of(s, 0.025, 0.015)


# Every co-simulation trace any test records keeps the SMA wires within their limits: the
# temperature at or below T_max (the drive's guard; 393.15 K by default, no test changes it), and
# no heating of a wire at or past its rated stress (172 MPa; the drive's stress guard): above it
# the stress can only be the plant's load (a fall, an impact), never the drive's doing.
T_MAX = 393.15
SIGMA_MAX = 172e6


@pytest.fixture(autouse=True, scope="session")
def _wire_limits_on_every_trace():
    from cosim.master import observers

    original = observers.TraceRecorder.table

    def checked(self):
        table = original(self)
        for name, values in table.items():
            if name.endswith(".T_out") and len(values):
                assert values.max() <= T_MAX + 1e-9, f"{name} reached {values.max():.2f} K, above T_max {T_MAX} K"
            if name.endswith(".sigma_out") and len(values):
                volts = table[name[:-len("sigma_out")] + "V_out"]
                heated = values[(values >= SIGMA_MAX) & (volts > 0)]
                assert not len(heated), f"{name}: heated at {heated.max() / 1e6:.1f} MPa, past the rated {SIGMA_MAX / 1e6:g} MPa"
        return table

    observers.TraceRecorder.table = checked
    yield
    observers.TraceRecorder.table = original
