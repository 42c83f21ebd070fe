"""Gymnasium environments for fishsim (registered under the ``fishsim`` namespace).

``import envs`` registers:

* ``fishsim/StiffnessScheduling-v0``: :class:`envs.stiffness_scheduling.StiffnessSchedulingEnv`,
  command the modules' internal forces while the drive frequency changes.

Without importing envs first, ``gymnasium.make("envs:fishsim/StiffnessScheduling-v0")`` imports it.
Scripted baselines are in :mod:`envs.baselines`, evaluation in :mod:`envs.evaluate`.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["STIFFNESS_SCHEDULING_ID", "register_envs"]

STIFFNESS_SCHEDULING_ID = "fishsim/StiffnessScheduling-v0"


def register_envs() -> None:
    """Register the fishsim environments with Gymnasium (idempotent)."""
    if STIFFNESS_SCHEDULING_ID not in registry:
        # the env truncates itself at episode_duration, so no TimeLimit (max_episode_steps) here
        register(id=STIFFNESS_SCHEDULING_ID, entry_point="envs.stiffness_scheduling:StiffnessSchedulingEnv")


register_envs()
