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
    """The paper scenario's setup and its pattern (the paper's best xed, xsd)."""
    from pathlib import Path

    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    s = setup(load(Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"))
    return s, pattern_of(s, 0.025, 0.015)
