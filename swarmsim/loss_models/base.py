"""The interface of a radio loss model: the probability that one message arrives.

For every ordered pair in range the radio (:func:`swarmsim.radio.exchange`) asks the
loss model of ``radio.loss_model`` for the delivery probability of a heartbeat
(sender -> receiver) and of its acknowledgement (receiver -> sender), from q_c at the
two ends; the compiled exchange then draws against them.
"""

from __future__ import annotations

import numpy as np


class LossModel:
    """One loss model; subclasses give :meth:`delivery`."""

    name = "base"
    label = "base"

    def delivery(self, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
        """Probability that a message from robots with q_c ``q_from`` reaches robots with ``q_to``."""
        raise NotImplementedError
