"""Fixtures of the viewer tests: the scenario and an in-process viewer on a free port."""

import pytest
from viewer_helpers import SCENARIO, free_port


@pytest.fixture(scope="module")
def scenario():
    """The README's scenario, run without stopping at consensus (so a watched run never ends early)."""
    from swarmsim import load_scenario

    return load_scenario(SCENARIO, ["run.stop_at_consensus=false"])


@pytest.fixture
def app(scenario):
    """A viewer on a free loopback port at 2 steps per frame; it plays once a probe connects."""
    from swarmsim.viewer.server import ViewerApp

    viewer = ViewerApp(scenario, seed=11, port=free_port(), steps_per_frame=2, scenario_source=str(SCENARIO))
    try:
        yield viewer
    finally:
        viewer.close()
