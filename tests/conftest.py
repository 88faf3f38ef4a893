import pytest

from cosim.body import body_model
from cosim.gait import scale_to_robot, winter_gait


@pytest.fixture(scope="session")
def paper_body():
    return body_model(0.40, 1.0)


@pytest.fixture(scope="session")
def paper_gait(paper_body):
    return scale_to_robot(winter_gait().normalised, paper_body, 3.0, 0.12, 0.2, 3.0,
                          {"hip_height_min": 0.17, "hip_height_max": 0.18})
