"""Fixtures of the viewer tests: the scenario and an in-process viewer on a free port."""

import pytest
from viewer_helpers import SCENARIO, free_port


@pytest.fixture(scope="module")
def scenario():
    from swarmsim import load_scenario

    return load_scenario(SCENARIO)


@pytest.fixture
def app(scenario):
    """A viewer on a free loopback port, playing at 2 steps per frame."""
    from viewer.server import ViewerApp

    viewer = ViewerApp(scenario, seed=11, port=free_port(), steps_per_frame=2, scenario_source=str(SCENARIO))
    try:
        yield viewer
    finally:
        viewer.close()
