"""Gymnasium environments for fishsim (registered under the ``fishsim`` namespace).

``import envs`` registers:

* ``fishsim/StiffnessScheduling-v0``: :class:`envs.stiffness_scheduling.StiffnessSchedulingEnv`,
  command the modules' internal forces while the drive frequency changes; its vector entry
  point (``gymnasium.make_vec``) is :class:`envs.stiffness_scheduling_vector.StiffnessSchedulingVectorEnv`,
  all sub-envs' fish in one compiled call per step.

``import fishsim`` registers the same ids (see :mod:`fishsim.registration`); Gymnasium imports
``envs`` when an environment is made.
Scripted baselines are in :mod:`envs.baselines`, evaluation in :mod:`envs.evaluate`.
"""

from __future__ import annotations

from fishsim.registration import STIFFNESS_SCHEDULING_ID, register_envs

__all__ = ["STIFFNESS_SCHEDULING_ID", "register_envs"]

register_envs()
