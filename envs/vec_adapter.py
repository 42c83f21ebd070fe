"""A Stable-Baselines3 ``VecEnv`` over any Gymnasium ``VectorEnv`` (needs the optional ``rl`` extra).

SB3 steps its own vector-env type; Gymnasium 1.x vector envs (``make_vec`` "sync" / "async",
or a native ``vector_entry_point`` env) have a different contract. :class:`GymnasiumVecEnv`
translates one into the other, so training code written against ``gymnasium.vector.VectorEnv``
takes any of them:

* auto-reset: SB3 expects the reset observation in the step that ends an episode and the last
  observation in ``info["terminal_observation"]``. That is Gymnasium's ``AutoresetMode.SAME_STEP``
  (``make_vec(..., vector_kwargs={"autoreset_mode": "SameStep"})``); a vector env in another
  mode is refused with a message saying so.
* infos: Gymnasium batches them as a dict of arrays with ``_key`` masks; SB3 wants one dict per
  env. Only what SB3 reads is built: ``terminal_observation``, ``TimeLimit.truncated`` (a
  truncation bootstraps the value, a termination does not) and ``episode`` (return, length and
  wall time, as SB3's ``Monitor`` would write: ``rollout/ep_rew_mean`` in the logs), plus
  ``termination_reason`` when the env reports one. Converting every info key of every step costs
  more than the step itself for small envs, so the rest is dropped.
* seeding: ``seed(s)`` makes the next ``reset`` use seeds ``s, s + 1, ...`` per sub-env (SB3's rule).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn

__all__ = ["GymnasiumVecEnv", "EpisodeRecord"]


class EpisodeRecord(tuple):
    """(timesteps at the episode's end, sub-env index, return, length in steps, termination reason)."""

    __slots__ = ()

    def __new__(cls, timesteps: int, env_index: int, episode_return: float, length: int, reason: str):
        return super().__new__(cls, (timesteps, env_index, episode_return, length, reason))


class GymnasiumVecEnv(VecEnv):
    """SB3 view of a Gymnasium vector env whose ``metadata["autoreset_mode"]`` is ``SAME_STEP``.

    Args:
        venv: a ``gymnasium.vector.VectorEnv`` (sync, async or native), in SAME_STEP auto-reset.

    Attributes:
        episodes: every finished episode as an :class:`EpisodeRecord` (raw, unnormalised return),
            in the order they ended.
    """

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        if not isinstance(venv, gym.vector.VectorEnv):
            raise TypeError(f"venv must be a gymnasium.vector.VectorEnv, got {type(venv).__name__}")
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP and mode != AutoresetMode.SAME_STEP.value:
            raise ValueError(f"the vector env auto-resets in mode {mode!r}; SB3 needs AutoresetMode.SAME_STEP "
                             "(make_vec(..., vector_kwargs={'autoreset_mode': 'SameStep'}))")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(self.num_envs)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        self._started = np.full(self.num_envs, time.perf_counter())
        self._t0 = time.perf_counter()
        self._steps = 0
        self.episodes: list[EpisodeRecord] = []

    # ------------------------------------------------------------------ SB3 VecEnv API
    def reset(self) -> VecEnvObs:
        seeds = [s for s in self._seeds] if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds, options=self._options[0] if self._options and self._options[0] else None)
        self._reset_seeds()
        self._reset_options()
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._started[:] = time.perf_counter()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async before step_wait"
        obs, reward, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        reward = np.asarray(reward, dtype=np.float32)
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        dones = terminated | truncated
        self._steps += self.num_envs
        self._returns += reward
        self._lengths += 1
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if np.any(dones):
            final_obs = infos.get("final_obs")
            final_info = infos.get("final_info", {})
            reasons = final_info.get("termination_reason")
            now = time.perf_counter()
            for i in np.flatnonzero(dones):
                info = out[i]
                info["terminal_observation"] = final_obs[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info["episode"] = {"r": float(self._returns[i]), "l": int(self._lengths[i]),
                                   "t": round(now - self._t0, 6)}
                reason = "" if reasons is None else str(reasons[i] or "")
                if reason:
                    info["termination_reason"] = reason
                self.episodes.append(EpisodeRecord(self._steps, int(i), float(self._returns[i]),
                                                   int(self._lengths[i]), reason))
                self._returns[i] = 0.0
                self._lengths[i] = 0
                self._started[i] = now
        return obs, reward, dones, out

    def close(self, terminate: bool = False) -> None:
        """Close the vector env; ``terminate`` stops worker processes without waiting for them."""
        if terminate:
            try:
                self.venv.close(terminate=True)
                return
            except TypeError:  # a vector env whose close takes no arguments
                pass
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        if attr_name == "render_mode":  # a vector env has one render mode for all its sub-envs
            return [getattr(self.venv, "render_mode", None) for _ in self._get_indices(indices)]
        values = list(self.venv.get_attr(attr_name))
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        if indices is not None and list(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError("set_attr on a subset of a Gymnasium vector env is not supported")
        self.venv.set_attr(attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        values = list(self.venv.call(method_name, *method_args, **method_kwargs))
        return [values[i] for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        # the sub-envs live behind the vector env (possibly in other processes): report unwrapped
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    @property
    def steps_per_second(self) -> float:
        """Env steps (summed over sub-envs) per wall second since construction."""
        return self._steps / max(time.perf_counter() - self._t0, 1e-9)
