"""Run seeded episodes of ``fishsim/StiffnessScheduling-v0`` per policy and tabulate the results.

    python -m envs.evaluate --episodes 5 --duration 10
    fishsim evaluate --episodes 5 --duration 10

Episode k of every policy uses env seed ``seed + k``, so all policies see the same drive
frequency profiles and starting states.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the ids)
from envs.baselines import BASELINES, Policy

__all__ = ["EpisodeResult", "PolicySummary", "run_episode", "evaluate", "format_table", "main"]


@dataclass(frozen=True)
class EpisodeResult:
    """One episode: total reward, mean forward speed (m/s), mean drive power (W), steps, end reason."""

    seed: int
    episode_return: float
    mean_speed: float
    mean_power: float
    steps: int
    termination_reason: str


@dataclass(frozen=True)
class PolicySummary:
    """Mean and sample standard deviation (ddof = 1; 0 for one episode) over the episodes."""

    policy: str
    episodes: tuple[EpisodeResult, ...]

    def _stat(self, name: str) -> tuple[float, float]:
        values = np.array([getattr(e, name) for e in self.episodes], dtype=float)
        spread = float(values.std(ddof=1)) if values.size > 1 else 0.0
        return float(values.mean()), spread

    @property
    def episode_return(self) -> tuple[float, float]:
        """(mean, std) of the episode return."""
        return self._stat("episode_return")

    @property
    def speed(self) -> tuple[float, float]:
        """(mean, std) of the episodes' mean forward speed, m/s."""
        return self._stat("mean_speed")

    @property
    def power(self) -> tuple[float, float]:
        """(mean, std) of the episodes' mean drive power, W."""
        return self._stat("mean_power")

    @property
    def terminated(self) -> int:
        """Number of episodes that terminated early."""
        return sum(1 for e in self.episodes if e.termination_reason)


def run_episode(env: gym.Env, policy: Policy, seed: int) -> EpisodeResult:
    """Run one episode of ``env`` with ``policy`` from ``env.reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    total = speed = power = 0.0
    steps = 0
    reason = ""
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        speed += info["forward_speed"]
        power += info["drive_power"]
        steps += 1
        if terminated or truncated:
            reason = info.get("termination_reason", "") if terminated else ""
            break
    return EpisodeResult(seed, total, speed / steps, power / steps, steps, reason)


def evaluate(policies: Sequence[str] = ("fixed", "random", "matched"), n_episodes: int = 5, seed: int = 0,
             env_kwargs: dict[str, Any] | None = None,
             progress: Callable[[str, int], None] | None = None) -> list[PolicySummary]:
    """Run ``n_episodes`` seeded episodes (env seeds seed .. seed + n - 1) per baseline policy.

    Args:
        policies: names from :data:`envs.baselines.BASELINES`.
        n_episodes: episodes per policy (>= 1).
        seed: first env seed.
        env_kwargs: passed to ``gymnasium.make("fishsim/StiffnessScheduling-v0", **env_kwargs)``.
        progress: called as progress(policy, episode_index) after each episode.
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
    unknown = [p for p in policies if p not in BASELINES]
    if unknown:
        raise ValueError(f"unknown policies {unknown}; choose from {sorted(BASELINES)}")
    env = gym.make(envs.STIFFNESS_SCHEDULING_ID, **(env_kwargs or {}))
    try:
        summaries = []
        for name in policies:
            policy = BASELINES[name](env)
            results = []
            for k in range(n_episodes):
                results.append(run_episode(env, policy, seed + k))
                if progress is not None:
                    progress(name, k)
            summaries.append(PolicySummary(policy.name, tuple(results)))
        return summaries
    finally:
        env.close()


def format_table(summaries: Sequence[PolicySummary]) -> str:
    """A plain-text table: mean +- std of return, speed (m/s) and power (W) per policy."""
    header = f"{'policy':<13} {'episodes':>8} {'return':>17} {'speed m/s':>17} {'power W':>17} {'terminated':>10}"
    lines = [header, "-" * len(header)]

    def cell(stat: tuple[float, float], digits: int) -> str:
        mean, std = stat
        return f"{mean:>8.{digits}f} ± {std:<6.{digits}f}"

    for s in summaries:
        lines.append(f"{s.policy:<13} {len(s.episodes):>8} {cell(s.episode_return, 2):>17} "
                     f"{cell(s.speed, 3):>17} {cell(s.power, 3):>17} {s.terminated:>10}")
    return "\n".join(lines)


def summaries_to_json(summaries: Sequence[PolicySummary]) -> list[dict[str, Any]]:
    """JSON-ready records (SI units) of the summaries and their episodes."""
    out = []
    for s in summaries:
        out.append({
            "policy": s.policy,
            "return_mean": s.episode_return[0], "return_std": s.episode_return[1],
            "speed_mean": s.speed[0], "speed_std": s.speed[1],
            "power_mean": s.power[0], "power_std": s.power[1],
            "episodes": [e.__dict__ for e in s.episodes],
        })
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m envs.evaluate``: print the table."""
    parser = argparse.ArgumentParser(prog="python -m envs.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5, help="episodes per policy (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="first env seed (default 0)")
    parser.add_argument("--duration", type=float, default=10.0, help="episode duration, s (default 10)")
    parser.add_argument("--policy", action="append", choices=sorted(BASELINES),
                        help="policy to run (repeat; default all)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--duration must be a finite number > 0 s, got {args.duration}")
    summaries = evaluate(args.policy or ("fixed", "random", "matched"), args.episodes, args.seed,
                         {"episode_duration": args.duration})
    print(format_table(summaries))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
