"""The closed loop: the re-planner that flies a plan and plans again from what it measures.

* :mod:`slung.closedloop.replanning`: :class:`~slung.closedloop.replanning.Replanner`
  (``slung.Replanner``), a receding-horizon loop over :mod:`slung.planner` and
  :mod:`slung.control`;
* :mod:`slung.closedloop.replan_options`: its options (``slung.ReplanOptions``) and their
  checks from plain data (env keywords, CLI ``KEY=VALUE`` pairs, JSON metadata);
* :mod:`slung.closedloop.estimation`: the state observer and the measurement guard;
* :mod:`slung.closedloop.contingency`: the safety guard and its fallbacks (brake, hold, evade).

Nothing is imported here: the re-planner loads CasADi and the planner, and the estimator
alone should not.
"""
