"""The Gymnasium environment fishsim/StiffnessScheduling-v0, its baselines and evaluation."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs.baselines import FixedForce, MatchedForce, RandomForce
from envs.evaluate import evaluate, format_table, run_episode
from envs.stiffness_scheduling import StiffnessSchedulingEnv
from fishsim.body import build_model, default_fish
from fishsim.drive import AngleDrive, FrequencyProfile
from fishsim.hydro import FluidSpec
from fishsim.schedule import ActuatorBank, LinearDriverSpec
from fishsim.sim import Simulator

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = envs.STIFFNESS_SCHEDULING_ID


@pytest.fixture(scope="module")
def fish_model():
    return build_model(default_fish(4, "free"))


def test_check_env_passes_without_warnings() -> None:
    """Gymnasium's own checker (spaces, seeding, reset/step types, render) raises no warning."""
    env = gym.make(ENV_ID, episode_duration=1.0, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)
    env.close()


def test_make_by_id_after_import_fishsim_without_importing_envs() -> None:
    """gym.make works after ``import envs``; in a fresh interpreter it works after ``import
    fishsim`` alone, and importing the library (fishsim, its CLI) never imports envs."""
    env = gym.make(ENV_ID, episode_duration=0.2)
    assert isinstance(env.unwrapped, StiffnessSchedulingEnv)
    env.close()
    code = (
        "import sys, fishsim, fishsim.cli, gymnasium as gym\n"
        "assert 'envs' not in sys.modules, 'the library imported envs'\n"
        f"env = gym.make('{ENV_ID}', episode_duration=0.2)\n"
        "obs, _ = env.reset(seed=0); print(obs.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(20,)"


def _rollout(seed: int, steps: int, fish_model) -> tuple[np.ndarray, np.ndarray]:
    env = StiffnessSchedulingEnv(fish_model, episode_duration=steps * 0.1)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(observations), np.array(rewards)


def test_same_seed_same_episode(fish_model) -> None:
    """Two runs with reset(seed=3) and the same seeded actions give bit-identical observations
    and rewards; another seed gives another episode (another frequency profile)."""
    obs_a, rew_a = _rollout(3, 15, fish_model)
    obs_b, rew_b = _rollout(3, 15, fish_model)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _ = _rollout(4, 15, fish_model)
    assert not np.array_equal(obs_a, obs_c)


def test_env_matches_the_simulator_step_for_step(fish_model) -> None:
    """With a constant action equal to the initial one the drivers stay settled, so the env must reproduce
    fishsim.sim.Simulator exactly (same RK4 steps, same split at a frequency switch that falls
    inside a step at t = 1.003 s). Tolerance 1e-9 m / 1e-9 rad: only the summation order of
    the step-splitting differs (seen: identical to ~1e-15)."""
    profile = FrequencyProfile((0.0, 1.003), (2.0, 2.4))
    env = StiffnessSchedulingEnv(fish_model, frequency_profile=profile, episode_duration=2.0, reset_noise_scale=0.0,
                                 initial_action=0.25)
    env.reset(seed=0)
    action = np.full(4, 0.25, dtype=np.float32)
    for _ in range(20):
        env.step(action)
    force = env.action_to_force(0.25)
    assert force == 66.25
    bank = ActuatorBank(LinearDriverSpec(force_min=10.0, force_max=100.0), 4)
    tr = Simulator(fish_model, fluid=FluidSpec(), drive=AngleDrive(0.3, profile), forces=force, actuators=bank,
                   dt=4e-3).run(2.0, record_every=500)
    assert tr.t[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(env.state[:8], tr.q[-1], atol=1e-9)
    np.testing.assert_allclose(env.state[8:16], tr.v[-1], atol=1e-9)


def test_reward_terms_and_info(fish_model) -> None:
    """reward = w_f speed - w_p power, each term in info; the speed is the mean head-frame surge
    (so the head's x advances by about speed x 0.1 s per step once it heads along +x)."""
    env = StiffnessSchedulingEnv(fish_model, episode_duration=3.0, power_cost_weight=0.25, forward_reward_weight=2.0)
    env.reset(seed=1)
    for _ in range(30):
        _, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
        assert r == pytest.approx(info["reward_forward"] + info["reward_power"], abs=1e-12)
        assert info["reward_forward"] == pytest.approx(2.0 * info["forward_speed"], abs=1e-12)
        assert info["reward_power"] == pytest.approx(-0.25 * info["drive_power"], abs=1e-12)
        assert info["drive_power"] >= 0.0
        np.testing.assert_allclose(info["force_command"], 55.0)
    assert trunc and not term and info["termination_reason"] == ""
    assert info["time"] == pytest.approx(3.0)
    assert info["forward_speed"] > 0.2  # it swims (seen ~0.5 m/s at 3 s)


@pytest.mark.parametrize("bad, match", [
    (np.array([np.nan, 0, 0, 0]), "finite"),
    (np.array([0, 0, 1.5, 0]), r"action\[2\] = 1.5 is outside \[-1, 1\]"),
    (np.zeros(3), r"shape \(4,\)"),
    ("fast", "numbers"),
])
def test_bad_actions_raise(bad, match, fish_model) -> None:
    env = StiffnessSchedulingEnv(fish_model, episode_duration=1.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(bad)


def test_constructor_errors(fish_model) -> None:
    with pytest.raises(ValueError, match="whole number"):
        StiffnessSchedulingEnv(fish_model, control_period=0.1, dt=3e-2)
    with pytest.raises(ValueError, match="root = 'clamped'"):
        StiffnessSchedulingEnv(default_fish(4, "clamped"))
    with pytest.raises(ValueError, match="frequency_band"):
        StiffnessSchedulingEnv(fish_model, frequency_band=(2.0, 1.0))


def test_observation_bounds_hold_over_long_random_rollouts(fish_model) -> None:
    """The raw (unclipped, noise-free) observation stays inside the Box over 2 x 10 s of random
    actions (changing every 0.1 s, with frequency switches), so the clip never hides physics."""
    env = StiffnessSchedulingEnv(fish_model, episode_duration=10.0)
    low, high = env.observation_space.low.astype(float), env.observation_space.high.astype(float)
    policy = RandomForce(env, seed=0)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        while True:
            raw = env.raw_observation()
            assert np.all(raw >= low - 1e-6) and np.all(raw <= high + 1e-6), raw
            assert env.observation_space.contains(obs)
            obs, _, term, trunc, info = env.step(policy(obs))
            if term or trunc:
                break
        assert info["termination_reason"] in ("", "preload_lost")


def test_noisy_observations_stay_in_the_box(fish_model) -> None:
    env = StiffnessSchedulingEnv(fish_model, episode_duration=0.5, observation_noise=0.5)
    obs, _ = env.reset(seed=0)
    clean = env.raw_observation()
    assert env.observation_space.contains(obs)
    assert not np.allclose(obs, clean.astype(np.float32))
    for _ in range(5):
        obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        assert env.observation_space.contains(obs)


def test_preload_loss_terminates_with_a_reason(fish_model) -> None:
    """At the lowest force (10 N) the legs go slack while the fish swims (F_i <= 0 seen at
    ~1.1 s): the episode terminates with reason "preload_lost" and the module/leg named."""
    env = StiffnessSchedulingEnv(fish_model, frequency_profile=1.75, initial_action=-1.0, episode_duration=4.0)
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(-np.ones(4, dtype=np.float32))
        if term or trunc:
            break
    assert term and info["termination_reason"] == "preload_lost"
    assert "leg" in info["termination_detail"] and "<= 0" in info["termination_detail"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4, dtype=np.float32))


def test_matched_force_beats_fixed_mid_band_force(fish_model) -> None:
    """Over seeded 8 s episodes with random piecewise-constant drive frequencies in the band
    (env seeds 0-3, identical profiles for both policies), MatchedForce (default detuning
    0.985) beats FixedForce (the force matched to the band centre, 50.6 N) on every episode
    and by 1.0 on average (about half the measured mean, for platform-level changes of the
    physics). Measured with detuning 0.985 (the fin's added mass on): paired margins +3.17,
    +2.63, +1.86, +0.96 (mean +2.15, FixedForce returns ~30-34); with the exact match
    (detuning 1): +3.18, +2.66, +1.77, +0.94 (mean +2.13). On held-out seeds 4-11: mean +2.43
    (sd 0.77) at 0.985; at 1.0 seed 11 loses 23.7 (mean -1.04)."""
    env = StiffnessSchedulingEnv(fish_model, episode_duration=8.0)
    matched, fixed = MatchedForce(env), FixedForce(env)
    assert matched.detuning == 0.985
    assert fixed.force == pytest.approx(50.55, abs=0.05)
    margins = [run_episode(env, matched, s).episode_return - run_episode(env, fixed, s).episode_return
               for s in range(4)]
    assert min(margins) > 0.0 and np.mean(margins) > 1.0, margins


def test_matched_force_plan_and_floor(fish_model) -> None:
    """MatchedForce commands the modal match at the observed frequency / detuning (the first wet
    mode then sits at 2.0 / r Hz to 1e-6 Hz, the float32 action's resolution), for r = 1 and
    the default 0.985, and never less than its preload floor (12.9 N at 0.15 rad)."""
    env = StiffnessSchedulingEnv(fish_model)
    policy = MatchedForce(env)
    assert policy.force_floor == pytest.approx(12.868, abs=1e-3)
    for r in (1.0, 0.985):
        force = env.action_to_force(MatchedForce(env, detuning=r).action_for(2.0))
        assert env.modal_analysis.first_frequency(np.repeat(force[:, None], 2, axis=1)) == pytest.approx(2.0 / r, abs=1e-6)
    with pytest.raises(ValueError, match="detuning must be a finite number > 0"):
        MatchedForce(env, detuning=0.0)
    low = env.action_to_force(policy.action_for(0.9 * env.tunable_band.low))  # target clamped to the band's low end
    np.testing.assert_allclose(low, policy.force_floor, atol=1e-5)  # float32 action: ~3e-6 N steps
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(policy(obs), policy.action_for(float(obs[2])))


def test_evaluate_table(fish_model) -> None:
    summaries = evaluate(("fixed", "random"), n_episodes=2, seed=0, env_kwargs={"episode_duration": 0.5})
    table = format_table(summaries)
    assert "FixedForce" in table and "RandomForce" in table and "±" in table
    assert all(len(s.episodes) == 2 and s.episodes[0].steps == 5 for s in summaries)
    with pytest.raises(ValueError, match="unknown policies"):
        evaluate(("best",), n_episodes=1)


def test_make_vec_sync_and_async() -> None:
    """make_vec with sync and async vectorisation: sub-env k is seeded seed + k, so sync and
    async runs agree exactly."""
    results = []
    for mode in ("sync", "async"):
        vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, episode_duration=0.3)
        obs, _ = vec.reset(seed=7)
        assert obs.shape == (2, 20) and obs.dtype == np.float32
        actions = np.array([[0.5] * 4, [-0.5] * 4], dtype=np.float32)
        rewards = []
        for _ in range(3):
            obs, r, term, trunc, info = vec.step(actions)
            rewards.append(r)
        assert trunc.all()
        results.append((obs, np.array(rewards)))
        vec.close()
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_render_rgb_array(fish_model) -> None:
    """A top view: (400, 400, 3) uint8, the fin's orange and the water's blue are drawn, and
    the picture changes as the fish moves."""
    env = StiffnessSchedulingEnv(fish_model, episode_duration=1.0, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (400, 400, 3) and first.dtype == np.uint8
    colours = {tuple(c) for c in first.reshape(-1, 3)[::7]}
    assert (0xD8, 0xEC, 0xF7) in colours  # water
    assert np.any(np.all(np.abs(first.astype(int) - (0xE0, 0x7B, 0x00)) < 8, axis=-1))  # fin
    for _ in range(3):
        env.step(np.zeros(4, dtype=np.float32))
    assert not np.array_equal(first, env.render())
    env.close()


def test_cli_evaluate(capsys) -> None:
    """``fishsim evaluate`` prints the table; bad values end as one line with a non-zero exit."""
    from fishsim.cli import main

    assert main(["evaluate", "--episodes", "1", "--duration", "0.3", "--policy", "fixed"]) == 0
    out = capsys.readouterr().out
    assert "FixedForce" in out and "MatchedForce" not in out
    assert main(["evaluate", "--duration", "0.25"]) == 1  # not a whole number of 0.1 s steps
    err = capsys.readouterr().err
    assert err.startswith("fishsim: error:") and "control_period" in err and err.count("\n") == 1


def test_make_vec_with_profiles_of_different_lengths() -> None:
    """Sub-envs whose random profiles have different numbers of switches (30 s episodes, seeds
    0-3) still reset and step as a vector env: info["frequency_profile"] is the
    FrequencyProfile object (an object array in the vector info), not a ragged array."""
    vec = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="sync", episode_duration=30.0)
    _, info = vec.reset(seed=0)
    lengths = [len(p.times) for p in info["frequency_profile"]]
    assert len(set(lengths)) > 1, lengths
    vec.step(np.zeros((4, 4), dtype=np.float32))
    vec.close()
