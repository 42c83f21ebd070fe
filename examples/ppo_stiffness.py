"""Train PPO (Stable-Baselines3) briefly on ``fishsim/StiffnessScheduling-v0`` and compare it with
the scripted baselines on the same seeded episodes.

    pip install -e ".[rl]"       # torch (CPU build) and stable-baselines3
    python examples/ppo_stiffness.py --timesteps 20000 --episodes 4 --duration 8

PPO sees the env's observation as is (float32, bounded Box) and acts in [-1, 1] per module.
Training uses ``--n-envs`` sub-processes (SB3's SubprocVecEnv; 1 means in-process) with
episodes of ``--train-duration`` s. Evaluation runs PPO's deterministic (mean) action on env
seeds ``seed .. seed + episodes - 1`` next to FixedForce, RandomForce and MatchedForce and prints
:func:`envs.evaluate.format_table`. At ~27 env steps per second per core (benchmarks/bench_env.py)
20 000 timesteps take about 6 minutes on 2 cores: this is a demonstration of the wiring, not a
tuned agent.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import envs
from envs.baselines import BASELINES
from envs.evaluate import PolicySummary, format_table, run_episode

__all__ = ["train_ppo", "PPOPolicy", "compare", "main"]


def train_ppo(total_timesteps: int, *, n_envs: int = 1, seed: int = 0, env_kwargs: dict[str, Any] | None = None,
              n_steps: int = 256, batch_size: int = 64, verbose: int = 0):
    """A Stable-Baselines3 PPO (MlpPolicy) trained for ``total_timesteps`` env steps.

    Args:
        total_timesteps: env steps (summed over sub-envs); SB3 rounds up to whole rollouts of
            ``n_steps * n_envs``.
        n_envs: parallel training envs (SubprocVecEnv when > 1).
        seed: seeds the envs and the network.
        env_kwargs: passed to the env (e.g. ``{"episode_duration": 4.0}``).
        n_steps, batch_size: PPO's rollout length per env and minibatch size.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if total_timesteps < 1 or n_envs < 1:
        raise ValueError(f"total_timesteps and n_envs must be >= 1, got {total_timesteps}, {n_envs}")
    vec_env = make_vec_env(envs.STIFFNESS_SCHEDULING_ID, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs or {},
                           vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv)
    model = PPO("MlpPolicy", vec_env, n_steps=n_steps, batch_size=batch_size, seed=seed, verbose=verbose,
                device="cpu")
    model.learn(total_timesteps=total_timesteps)
    vec_env.close()
    return model


class PPOPolicy:
    """A trained SB3 model as an :class:`envs.baselines.Policy` (deterministic actions)."""

    name = "PPO"

    def __init__(self, model) -> None:
        self.model = model

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset (feed-forward policy)."""

    def __call__(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        action, _ = self.model.predict(observation, deterministic=True)
        return np.clip(action, -1.0, 1.0).astype(np.float32)  # the Gaussian's mean can leave the Box


def compare(model, n_episodes: int = 4, seed: int = 0, env_kwargs: dict[str, Any] | None = None,
            baselines: Sequence[str] = ("fixed", "random", "matched")) -> list[PolicySummary]:
    """PPO and the baselines on the same seeded episodes (env seeds seed .. seed + n - 1)."""
    env = gym.make(envs.STIFFNESS_SCHEDULING_ID, **(env_kwargs or {}))
    try:
        policies = [BASELINES[name](env) for name in baselines] + [PPOPolicy(model)]
        return [PolicySummary(p.name, tuple(run_episode(env, p, seed + k) for k in range(n_episodes)))
                for p in policies]
    finally:
        env.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000, help="PPO training env steps (default 20000)")
    parser.add_argument("--n-envs", type=int, default=2, help="training sub-processes (default 2)")
    parser.add_argument("--train-duration", type=float, default=4.0, help="training episode length, s (default 4)")
    parser.add_argument("--episodes", type=int, default=4, help="evaluation episodes per policy (default 4)")
    parser.add_argument("--duration", type=float, default=8.0, help="evaluation episode length, s (default 8)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    model = train_ppo(args.timesteps, n_envs=args.n_envs, seed=args.seed,
                      env_kwargs={"episode_duration": args.train_duration}, verbose=1)
    trained = time.perf_counter() - started
    # evaluation seeds start after the training seeds' range so the profiles are unseen
    summaries = compare(model, args.episodes, 10_000 + args.seed, {"episode_duration": args.duration})
    print(f"PPO: {model.num_timesteps} timesteps in {trained:.0f} s; evaluation on env seeds "
          f"{10_000 + args.seed}..{10_000 + args.seed + args.episodes - 1}, {args.duration:g} s episodes")
    print(format_table(summaries))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
