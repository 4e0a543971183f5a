"""The compiled kernels of the simulation step, one module per concept.

Every module here is array code compiled by numba (see :mod:`swarmsim.jit`); the
modules beside the simulation (:mod:`swarmsim.commsmap`, :mod:`swarmsim.radio`, ...)
own the state and call them. Importing this package registers every kernel.
"""

from swarmsim.kernels import (
    act,
    choice,
    decision,
    diagnostics,
    factor,
    gp,
    matern,
    motion,
    planning,
    radio,
    sense,
    store,
    world,
)

__all__ = ["act", "choice", "decision", "diagnostics", "factor", "gp", "matern", "motion", "planning", "radio", "sense", "store",
           "world"]
