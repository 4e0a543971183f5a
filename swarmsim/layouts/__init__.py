"""Communication layouts, one module each, registered here and nowhere else.

To add a layout: write ``swarmsim/layouts/NAME.py`` with a subclass of
:class:`~swarmsim.layouts.base.Layout` and add an instance to :data:`LAYOUTS`.
``comms.layout: NAME`` then selects it; the plots take its label and colour.
"""

from swarmsim.layouts.base import Layout
from swarmsim.layouts.continuous import Continuous
from swarmsim.layouts.distributed import Distributed
from swarmsim.layouts.uniform import Uniform

LAYOUTS: dict[str, Layout] = {
    "continuous": Continuous(),
    "distributed": Distributed(),
    "uniform": Uniform(),
}

__all__ = ["LAYOUTS", "Layout"]
