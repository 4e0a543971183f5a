"""Loss model ``sender``: a message arrives with probability q_c at its sender."""

from __future__ import annotations

from swarmsim.kernels.radio import SENDER
from swarmsim.loss_models.base import LossModel


class SenderLoss(LossModel):
    """p = q_c(from): only where the message leaves matters."""

    name = "sender"
    label = "sender"
    rule = SENDER

    def delivery(self, q_from, q_to):
        return q_from
