"""Radio loss models, one module each, registered here and nowhere else.

To add a loss model: write ``swarmsim/loss_models/NAME.py`` with a subclass of
:class:`~swarmsim.loss_models.base.LossModel` and add an instance to :data:`LOSS_MODELS`.
``radio.loss_model: NAME`` then selects it.
"""

from swarmsim.loss_models.base import LossModel
from swarmsim.loss_models.both import BothEndsLoss
from swarmsim.loss_models.sender import SenderLoss

LOSS_MODELS: dict[str, LossModel] = {
    "sender": SenderLoss(),
    "both": BothEndsLoss(),
}

__all__ = ["LOSS_MODELS", "LossModel"]
