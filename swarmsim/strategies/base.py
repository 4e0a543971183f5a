"""The strategy interface: what a collective decision-making strategy decides.

A strategy is one module with one class derived from :class:`Strategy`, registered
in :data:`swarmsim.strategies.STRATEGIES`. All methods work on arrays over robots:
``idx`` is the index array of the robots concerned.
"""

from __future__ import annotations

import numpy as np

from swarmsim.decision import DecisionState
from swarmsim.jit import arg
from swarmsim.kernels import decision as kdecision


class Strategy:
    """Base class: the estimate of the last E period, no modulation, no belief change.

    ``hears_beliefs = True`` declares that :meth:`on_beliefs` wants the opinions taken
    each step; the decision loop calls it for such a strategy only.
    """

    name = "base"
    label = "base"  # as the plots name it
    hears_beliefs = False
    #: The strategy-specific sections (``dmmd``, ``mfdm``) it reads; runs that differ only
    #: in another one are the same run (``swarmsim tune`` reuses them; tests/test_reads.py).
    reads_sections: tuple[str, ...] = ("dmmd", "mfdm")
    #: The compiled decision work that is this strategy's hooks (:func:`swarmsim.kernels.decision.decide`;
    #: DMMD sets it), or None (a plug-in's): the loop then calls the hooks (:meth:`compiled_rule`).
    rule: int | None = None
    #: The hooks a compiled rule stands for: a class below the one that sets :attr:`rule` that
    #: overrides any of them (or an instance that replaces one) takes the Python path.
    HOOKS = ("vote", "end_exploration", "end_dissemination", "on_beliefs", "after_step")

    def __init__(self, scenario):
        self.scenario = scenario

    def compiled_rule(self) -> int | None:
        """:attr:`rule` (for DMMD, with its ``dmmd.tie``) where it describes this strategy's hooks, else
        None: the class that sets it must be the last to define any of :attr:`HOOKS`, and
        :attr:`hears_beliefs` must be False."""
        klass = next((k for k in type(self).__mro__ if "rule" in vars(k)), Strategy)
        rule = vars(klass)["rule"]
        if rule is None or self.hears_beliefs or any(getattr(type(self), h) is not getattr(klass, h) for h in self.HOOKS):
            return None
        return self.rule_for(rule)

    def rule_for(self, rule: int) -> int:
        """The compiled rule of :attr:`rule` under this run's scenario (DMMD: its tie rule)."""
        return rule

    def setup(self, d: DecisionState) -> None:
        """Initialise any strategy-specific arrays of ``d`` (called once)."""

    def vote(self, d: DecisionState) -> np.ndarray:
        """The opinion (0 or 1) each robot's heartbeat carries, shape (N,): its belief.

        Receivers record it in B when the sender is in D; a strategy that votes with
        something else (MFDM with ``mfdm.vote: estimate``) overrides this.
        """
        return d.belief

    def end_exploration(self, d: DecisionState, idx: np.ndarray) -> np.ndarray:
        """Update the estimate from the E period just ended; return the modulation g."""
        self.update_estimate_last_period(d, idx)
        return np.ones(len(idx))

    def end_dissemination(self, d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> None:
        """Apply the belief update at the end of D (B is cleared afterwards by the loop)."""

    def on_beliefs(self, d: DecisionState, receivers: np.ndarray, senders: np.ndarray, t: int) -> None:
        """Called with the opinions taken this step (senders in D), in ascending pair order,
        after they are recorded: ``d.beliefs.opinion_of(receivers, senders)`` gives them (only
        if :attr:`hears_beliefs`)."""

    def after_step(self, d: DecisionState, t: int) -> None:
        """Called at the end of every timestep."""

    @staticmethod
    def update_estimate_last_period(d: DecisionState, idx: np.ndarray) -> None:
        """estimate = fraction of feature-1 samples in the E period just ended."""
        kdecision.estimate_last_period(arg(idx, np.int64), d.samples_one, d.samples_total, d.estimate)


def majority(d: DecisionState, idx: np.ndarray, tie: str, own: np.ndarray | None = None) -> np.ndarray:
    """Majority over the latest opinion of each distinct sender in B plus the robot's own vote.

    The own vote is the robot's belief unless ``own`` gives another (MFDM's estimate
    vote). Ties keep the robot's belief (``tie='keep'``) or choose 1 (``tie='one'``).
    """
    idx = arg(idx, np.int64)
    own = d.belief[idx] if own is None else arg(own, np.int8)
    return kdecision.majority(idx, d.belief, own, d.beliefs.opinion, d.beliefs.size, tie == "one")


def pick_random_sender(d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One sender chosen uniformly from each robot's B; -1 where B is empty.

    Draws one uniform per robot in ``idx`` whether or not its B is empty.
    """
    u = rng.random(len(idx))
    return kdecision.random_sender(arg(idx, np.int64), u, d.beliefs.sender, d.beliefs.size)
