"""The model: the team's parameters, its kinematics and dynamics, and the obstacle geometry.

* :mod:`slung.model.system`: :class:`~slung.model.system.System` (masses, cable lengths, g)
  and the layout of the model parameters ``theta``;
* :mod:`slung.model.kinematics`: UAV positions from the payload position and cable angles;
* :mod:`slung.model.dynamics`: the symbolic (CasADi) :class:`~slung.model.dynamics.Model`,
  with :mod:`slung.model.integrators` (Euler, RK4) and :mod:`slung.model.compiled` (its
  functions compiled to C and cached);
* :mod:`slung.model.fast_model`: the same dynamics in numpy, for the simulators and
  controllers (:mod:`slung.model._sx_numpy` evaluates CasADi expressions in numpy);
* :mod:`slung.model.geometry`: cylinders and boxes, their prisms and exact distances;
* :mod:`slung.model.blocks`: named blocks of a flat vector (``theta``, the NLP's vectors).

Nothing is imported here, so that ``import slung.model.geometry`` stays light.
"""
