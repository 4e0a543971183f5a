"""The interface of a radio loss model: the probability that one message arrives.

For every ordered pair in range the radio (:func:`swarmsim.radio.exchange`) asks the
loss model of ``radio.loss_model`` for the delivery probability of a heartbeat
(sender -> receiver) and of its acknowledgement (receiver -> sender), from q_c at the
two ends; the compiled exchange then draws against them. A model may also name the
compiled exchange's own formula for it (:attr:`LossModel.rule`, the built-ins do): the
step then computes the probabilities in the same compiled call, with the same values.
"""

from __future__ import annotations

import numpy as np


class LossModel:
    """One loss model; subclasses give :meth:`delivery`."""

    name = "base"
    label = "base"
    #: The compiled exchange's formula for :meth:`delivery` (:data:`swarmsim.kernels.radio.SENDER`
    #: or ``BOTH``), or None (a plug-in's): used only where the class that sets it also defines
    #: :meth:`delivery`, so a subclass that changes the probabilities keeps its own.
    rule: int | None = None

    def compiled_rule(self) -> int | None:
        """:attr:`rule` where it describes this model's :meth:`delivery`, else None."""
        for klass in type(self).__mro__:
            if "delivery" in vars(klass):
                return vars(klass).get("rule")
        return None

    def delivery(self, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
        """Probability that a message from robots with q_c ``q_from`` reaches robots with ``q_to``."""
        raise NotImplementedError
