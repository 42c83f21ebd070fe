"""CI smoke test of examples/ppo_stiffness.py (needs the optional ``rl`` extra: stable-baselines3, torch)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ppo_stiffness.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("ppo_stiffness", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ppo_trains_a_few_hundred_steps_and_is_compared_with_the_baselines(example) -> None:
    """256 PPO timesteps (2 rollouts of 128 on 1 s episodes): the second rollout's update changes
    the network (against the same seed stopped after one rollout), the policy's actions lie in
    the action Box, and the comparison has PPO beside the baselines on the same seeded
    episodes (same steps, finite returns). ~15 s on 2 cores."""
    import torch

    torch.manual_seed(0)
    kwargs = {"episode_duration": 1.0}
    untrained = example.train_ppo(1, seed=0, env_kwargs=kwargs, n_steps=128)  # one rollout, one update
    before = [p.detach().clone() for p in untrained.policy.parameters()]
    model = example.train_ppo(256, seed=0, env_kwargs=kwargs, n_steps=128)
    assert model.num_timesteps == 256
    after = list(model.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(after, before)), "training did not change the network"
    summaries = example.compare(model, n_episodes=1, seed=0, env_kwargs={"episode_duration": 0.5},
                                baselines=("fixed",))
    assert [s.policy for s in summaries] == ["FixedForce", "PPO"]
    assert all(s.episodes[0].steps == 5 and np.isfinite(s.episode_return[0]) for s in summaries)
    policy = example.PPOPolicy(model)
    action = policy(np.zeros(20, dtype=np.float32))
    assert action.shape == (4,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1.0)
    assert "PPO" in example.format_table(summaries)
