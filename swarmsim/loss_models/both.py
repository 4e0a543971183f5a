"""Loss model ``both``: a message arrives with probability q_c(sender) * q_c(receiver)."""

from __future__ import annotations

from swarmsim.kernels.radio import BOTH
from swarmsim.loss_models.base import LossModel


class BothEndsLoss(LossModel):
    """p = q_c(from) * q_c(to): both ends can lose it."""

    name = "both"
    label = "both"
    rule = BOTH

    def delivery(self, q_from, q_to):
        return q_from * q_to
