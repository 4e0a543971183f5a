"""swarmsim: collective decision making by robot swarms in communication-constrained environments.

>>> import swarmsim
>>> scenario = swarmsim.load_scenario("scenarios/continuous.yaml", ["decision.strategy=dmmd"])
>>> sim = swarmsim.make_simulation(scenario, seed=7)
>>> while not sim.done:
...     sim.step()
>>> sim.result().outcome
'correct'
"""

from swarmsim.errors import ScenarioError
from swarmsim.scenario import Scenario, load_scenario
from swarmsim.simulation import Simulation, Snapshot


def __getattr__(name: str):
    # ``__version__`` is read on first use: the package metadata costs start-up time.
    if name == "__version__":
        from swarmsim.process import package_version

        return package_version()
    raise AttributeError(f"module 'swarmsim' has no attribute {name!r}")


def make_simulation(scenario: Scenario, seed=None, record_trace: bool = False) -> Simulation:
    """A :class:`Simulation`, with ``comms.map_file`` and the maps of ``dynamics.schedule`` (if any)
    read from disk."""
    from swarmsim.mapfile import load_quality_map, load_schedule_maps

    quality = None
    if scenario.comms.map_file:
        quality = load_quality_map(scenario.comms.map_file, scenario.arena.size)
    return Simulation(scenario, seed=seed, quality_map=quality, record_trace=record_trace,
                      schedule_maps=load_schedule_maps(scenario))


__all__ = ["Scenario", "ScenarioError", "Simulation", "Snapshot", "load_scenario", "make_simulation", "__version__"]
