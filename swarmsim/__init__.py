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
from swarmsim.outcomes import Snapshot
from swarmsim.process import package_version
from swarmsim.simulation import Simulation


def __getattr__(name: str):
    # This file runs before every module of the core, which must import no YAML, image or
    # DataFrame module: the loader, make_simulation (its map reader: swarmsim.mapfile, whose
    # home it is, so that the modules below the Python API need not import this package) and
    # the DataFrames of a results folder come at first use. __version__ too, because reading
    # the package metadata costs start-up time.
    if name == "load_scenario":
        from swarmsim.scenario import load_scenario

        return load_scenario
    if name == "make_simulation":
        from swarmsim.mapfile import make_simulation

        return make_simulation
    if name in ("load_results", "load_traces"):
        import swarmsim.analysis

        return getattr(swarmsim.analysis, name)
    if name == "__version__":
        return package_version()
    raise AttributeError(f"module 'swarmsim' has no attribute {name!r}")


__all__ = ["Scenario", "ScenarioError", "Simulation", "Snapshot", "load_results", "load_scenario", "load_traces",
           "make_simulation", "__version__"]
