"""The choice strings of slung's public API: one ``Literal`` type each, and the tuple of its
values that the validators and the command-line ``choices=`` use (the same values, once).

A type checker flags ``slung.plan(scenario, collision="duall")``; at run time the validators
still raise :class:`~slung.errors.ValidationError` naming the field.
"""

from __future__ import annotations

from typing import Literal, get_args

Collision = Literal["dual", "distance"]  # OBCA dual model (the paper's method) / signed distance
Integrator = Literal["euler", "rk4"]  # transcription of the dynamics between nodes
MultiplierGuess = Literal["face", "zero"]  # the dual model's initial multipliers
Task = Literal["track", "reach"]  # follow a plan / deliver the payload, no reference
Backend = Literal["analytic", "mujoco"]  # simulator: rigid-cable point masses / MuJoCo
Action = Literal["force", "setpoint", "residual", "residual-force", "residual-tracker", "residual-tracker-integral"]
Expert = Literal["plan", "replan"]  # what expert_action flies: the plan by the cascade PID / the re-planner
Split = Literal["train", "val", "test"]  # a suite's scenario splits
SolveBackend = Literal["process", "ray"]  # who solves a dataset: a local process pool / Ray
BCLoss = Literal["mse", "nll"]  # behaviour cloning's action loss
Search = Literal["straight", "auto", "best"]  # the planner's guesses: straight line / detours on failure / all
FloorMode = Literal["auto", "on"]  # the floor bound in the NLP: once verify finds a plan below it / always

COLLISIONS: tuple[Collision, ...] = get_args(Collision)
INTEGRATORS: tuple[Integrator, ...] = get_args(Integrator)
MULTIPLIER_GUESSES: tuple[MultiplierGuess, ...] = get_args(MultiplierGuess)
TASKS: tuple[Task, ...] = get_args(Task)
BACKENDS: tuple[Backend, ...] = get_args(Backend)
ACTIONS: tuple[Action, ...] = get_args(Action)
EXPERTS: tuple[Expert, ...] = get_args(Expert)
SPLITS: tuple[Split, ...] = get_args(Split)
SOLVE_BACKENDS: tuple[SolveBackend, ...] = get_args(SolveBackend)
BC_LOSSES: tuple[BCLoss, ...] = get_args(BCLoss)
SEARCHES: tuple[Search, ...] = get_args(Search)
FLOOR_MODES: tuple[FloorMode, ...] = get_args(FloorMode)
