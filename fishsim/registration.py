"""Gymnasium registration of fishsim's environments, run by ``import fishsim`` and ``import envs``.

The entry point is a string, so registering imports nothing from ``envs``: the library still
never imports the environments; Gymnasium imports ``envs`` only when ``gymnasium.make`` builds
one. (Gymnasium 1.4 reads no ``gymnasium.envs`` package entry points, so this call is what
makes ``gymnasium.make("fishsim/StiffnessScheduling-v0")`` work after ``import fishsim``.)
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["STIFFNESS_SCHEDULING_ID", "register_envs"]

STIFFNESS_SCHEDULING_ID = "fishsim/StiffnessScheduling-v0"


def register_envs() -> None:
    """Register the fishsim environments with Gymnasium (idempotent)."""
    if STIFFNESS_SCHEDULING_ID not in registry:
        # the env truncates itself at episode_duration, so no TimeLimit (max_episode_steps) here
        # the vector entry point (make_vec's default mode): the native vector env (all fish in one
        # compiled call), or with backend="async" worker processes whose death is reported by index
        register(id=STIFFNESS_SCHEDULING_ID, entry_point="envs.stiffness_scheduling:StiffnessSchedulingEnv",
                 vector_entry_point="envs.vector:make_vector_env")
