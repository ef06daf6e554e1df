"""Ranking metrics of predicted returns, as r4 reports them.

>>> from r4.metrics import tau_b, pairwise_accuracy
>>> tau_b([1.0, 2.0, 3.0], [10.0, 20.0, 30.0])
1.0
>>> pairwise_accuracy([0.1, 0.5, 0.9], [0, 1, 2])
1.0
"""

from ._r4 import pairwise_accuracy, tau_b

__all__ = ["pairwise_accuracy", "tau_b"]
