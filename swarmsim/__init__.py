"""swarmsim: collective decision making by robot swarms in communication-constrained environments.

>>> import swarmsim
>>> scenario = swarmsim.load_scenario("continuous", ["decision.strategy=dmmd"])  # a shipped name, or a path
>>> sim = swarmsim.make_simulation(scenario, seed=7)
>>> while not sim.done:
...     sim.step()
>>> sim.result().outcome
'correct'
"""

from swarmsim.config import Scenario
from swarmsim.errors import ScenarioError
from swarmsim.process import package_version
from swarmsim.simulation import Simulation, Snapshot


def make_simulation(scenario: Scenario, seed=None, record_trace: bool = False) -> Simulation:
    """A :class:`Simulation`, with ``comms.map_file`` and the maps of ``dynamics.schedule`` (if any)
    read from disk."""
    from swarmsim.mapfile import load_maps  # at first use: see __getattr__

    quality, schedule = load_maps(scenario)
    return Simulation(scenario, seed=seed, quality_map=quality, record_trace=record_trace, schedule_maps=schedule)


def __getattr__(name: str):
    # This file runs before every module of the core, which must import no YAML or image
    # module: the loader (and make_simulation's map reader) come at first use. __version__
    # too, because reading the package metadata costs start-up time.
    if name == "load_scenario":
        from swarmsim.scenario import load_scenario

        return load_scenario
    if name == "__version__":
        return package_version()
    raise AttributeError(f"module 'swarmsim' has no attribute {name!r}")


__all__ = ["Scenario", "ScenarioError", "Simulation", "Snapshot", "load_scenario", "make_simulation", "__version__"]
