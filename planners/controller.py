"""The controller interface shared by the planners, and the receding-horizon loop.

A controller wraps a planner as a policy for an ordinary Gymnasium reset/step loop:
``act(obs) -> action`` (2,) in the env's action units, ``reset()`` at the start of
every episode, ``planning_time_s`` (wall time of this episode's plans) and
``plans`` (this episode's plans, each with ``actions`` and ``wall_time_s``).  It reads
the env's state from ``env.unwrapped`` (``q``, ``goal``, ``params``), not from ``obs``.
``act`` plays the current plan and asks for a new one (``_replan``) every
``replan_every`` steps or when the plan runs out.

The controllers by name: ``planners.factory.make_controller``.
"""
from __future__ import annotations

from typing import List, NamedTuple

import numpy as np

from .checks import check_int


class Plan(NamedTuple):
    """A shooting planner's plan: actions (N, 2) env units, controls (N, 2) m, cost (the
    task cost at the planning rho), wall_time_s."""

    actions: np.ndarray
    controls: np.ndarray
    cost: float
    wall_time_s: float


class RecedingHorizonController:
    """The receding-horizon loop; subclasses implement ``_replan() -> plan``."""

    def __init__(self, env, replan_every: int):
        check_int("replan_every", replan_every)
        self.env = env
        self.replan_every = replan_every
        self.reset()

    def reset(self) -> None:
        """Forget the plans (call at the start of every episode)."""
        self.plans: List = []
        self._plan = None
        self._index = 0  # steps taken from the current plan
        self._steps = 0  # steps taken this episode

    @property
    def planning_time_s(self) -> float:
        """Wall time of this episode's plans, s."""
        return sum(p.wall_time_s for p in self.plans)

    def act(self, obs=None) -> np.ndarray:
        """The next action (2,), in the env's action units (``obs`` is not needed)."""
        if self._plan is None or self._index >= min(self.replan_every, len(self._plan.actions)):
            result = self._replan()
            self.plans.append(result)
            self._plan, self._index = result, 0
        action = self._plan.actions[self._index]
        self._index += 1
        self._steps += 1
        return action

    def _replan(self):
        raise NotImplementedError


class OpenLoop(RecedingHorizonController):
    """The open-loop version of any controller: its first plan from the episode's start,
    played to its end, then zero actions."""

    def __init__(self, controller):
        self.controller = controller
        super().__init__(controller.env, replan_every=1)

    def act(self, obs=None) -> np.ndarray:
        if self._plan is None:
            self.controller.reset()
            self._plan = self.controller._replan()
            self.plans.append(self._plan)
        action = self._plan.actions[self._index] if self._index < len(self._plan.actions) else np.zeros(2)
        self._index += 1
        return action
