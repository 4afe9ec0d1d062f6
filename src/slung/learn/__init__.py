"""Learned components judged against the planner: warm-start models for IPOPT.

* :mod:`slung.learn.warmstart`: :class:`WarmStartModel` (predict a primal-dual initial point,
  save/load) and :func:`train_warmstart`;
* :mod:`slung.learn.layout`: the planner's NLP vectors in scenario-indexed form;
* :mod:`slung.learn.neighbour`: the nearest-neighbour baseline;
* :mod:`slung.learn.evaluate`: the harness (cold, nearest, learned primal / primal-dual, oracle);
* :mod:`slung.learn.cli`: ``slung train warmstart`` and ``slung evaluate warmstart``.
"""

from slung.learn.layout import Canonical, Layout

__all__ = ["Canonical", "Layout"]
