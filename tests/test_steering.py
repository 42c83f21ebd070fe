"""fishsim/Steering-v0: the env, its physics (bias angle, turning direction) and the HeadingController."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.optimize import brentq

import envs
from envs.evaluate import evaluate, summaries_to_json
from envs.steering import SteeringEnv, bias_angle, random_target_profile, wrap_angle
from envs.steering_baselines import HeadingController, StraightMatched
from fishsim.body import default_fish
from fishsim.sim import FishDynamics

ENV_ID = envs.STEERING_ID


def test_check_env_passes_without_warnings() -> None:
    """Gymnasium's checker (spaces, seeding, determinism, render) raises no warning, warnings as errors."""
    env = gym.make(ENV_ID, episode_duration=1.0, render_mode="rgb_array").unwrapped
    assert isinstance(env, SteeringEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)
    env.close()


def test_bias_angle_is_the_engines_static_equilibrium_to_1e_9() -> None:
    """One clamped module at rest with f1 != f2: the module angle where the simulator's own
    acceleration of that joint vanishes (brentq on FishDynamics.derivative, an independent path:
    Pinocchio's mass matrix, the compiled RAPRPM torques) equals :func:`bias_angle` (the root of
    fishsim.raprpm's tau(q, f1, f2)) to 1e-9 rad, for both signs and several differentials.
    f1 > f2 bends the module clockwise (q < 0). Also the small-differential limit: q -> tau(0)/K(0)
    (linearisation, relative error 3 % at ±1 N, shrinking with the differential)."""
    fish = default_fish(1, "clamped")
    module = fish.module_stack.modules[0]
    for f1, f2 in ((70.0, 40.0), (40.0, 70.0), (60.0, 55.0), (30.0, 12.0), (95.0, 90.0)):
        dyn = FishDynamics(fish, forces=np.array([[f1, f2]]))
        j = int(dyn.module_indices[0])

        def acceleration(q: float) -> float:
            x = dyn.initial_state(np.where(np.arange(dyn.nq) == j, q, 0.0))
            return float(dyn.derivative(0.0, x)[dyn.nq + j])

        lim = 0.99 * module.angle_limit
        engine_root = brentq(acceleration, -lim, lim, xtol=1e-15, rtol=1e-15)
        q = bias_angle(module, f1, f2)
        assert abs(q - engine_root) < 1e-9, (f1, f2, q, engine_root)
        assert abs(float(module.torque(q, f1, f2))) < 1e-9
        assert np.sign(q) == -np.sign(f1 - f2)
    stiffness = module.stiffness(0.0, 55.0, 55.0).total
    for delta in (1.0, 0.1):
        linear = float(module.torque(0.0, 55.0 + delta, 55.0 - delta)) / float(stiffness)
        exact = bias_angle(module, 55.0 + delta, 55.0 - delta)
        assert abs(exact - linear) < 0.03 * delta * abs(linear), (delta, exact, linear)
    assert bias_angle(module, 55.0, 55.0) == 0.0


def _constant_differential_run(differential_action: float, seconds: float = 8.0):
    env = gym.make(ENV_ID, episode_duration=seconds)
    base = env.unwrapped
    obs, info = env.reset(seed=3, options={"target_headings": ([0.0], [0.0])})
    action = np.concatenate((np.full(4, base.force_to_action(55.0)), np.full(4, differential_action))).astype(np.float32)
    headings, angles = [], []
    while True:
        obs, _, terminated, truncated, info = env.step(action)
        headings.append(info["heading"])
        angles.append(base.state[base._mi].mean())
        assert not terminated, info["termination_detail"]
        if truncated:
            break
    t = np.arange(1, len(headings) + 1) * base.control_period
    late = t > 3.0
    rate = float(np.polyfit(t[late], np.array(headings)[late], 1)[0])
    env.close()
    return rate, float(np.mean(np.array(angles)[late]))


def test_positive_differential_bends_the_modules_clockwise_and_turns_the_fish_counter_clockwise() -> None:
    """Legs at 55 ± 15 N on every module (differential action ±0.75 of 20 N) at 1.9 Hz, 0.3 rad:
    +15 N (leg 1 above leg 2) gives a mean module angle below 0 and a positive yaw rate
    (heading increasing, counter-clockwise); -15 N the mirror image, the rates equal within
    2 % (measured +0.262 / -0.261 rad/s, mean angles -0.0875 / +0.0841 rad); no differential
    swims straight (|rate| < 0.01 rad/s)."""
    plus_rate, plus_angle = _constant_differential_run(0.75)
    minus_rate, minus_angle = _constant_differential_run(-0.75)
    assert plus_angle < -0.05 and minus_angle > 0.05
    assert plus_rate > 0.2 and minus_rate < -0.2
    assert abs(plus_rate + minus_rate) < 0.02 * abs(plus_rate)
    straight_rate, _ = _constant_differential_run(0.0, seconds=6.0)
    assert abs(straight_rate) < 0.01


def test_heading_controller_holds_a_fixed_target() -> None:
    """A fixed target 45° (and -60°) off the start: HeadingController turns the fish onto it and
    then holds it within 0.5° over the episode's second half (measured max 0.27°); it beats
    swimming straight on the random-target task (return and heading error, seeds 0-1)."""
    env = gym.make(ENV_ID, episode_duration=20.0)
    for target_deg in (45.0, -60.0):
        obs, _ = env.reset(seed=0, options={"target_headings": ([0.0], [math.radians(target_deg)])})
        policy = HeadingController(env)
        policy.reset(0)
        errors = []
        for _ in range(200):
            obs, _, terminated, truncated, info = env.step(policy(obs))
            errors.append(info["heading_error"])
            assert not terminated
        errors_deg = np.degrees(np.abs(errors))
        assert errors_deg[100:].max() < 0.5, (target_deg, errors_deg[100:].max())
        assert abs(info["target_heading"] - math.radians(target_deg)) < 1e-12
    env.close()
    summaries = evaluate(("heading", "straight"), n_episodes=2, seed=0, env_id=ENV_ID,
                         env_kwargs={"episode_duration": 12.0})
    heading, straight = summaries
    assert heading.policy == "HeadingController" and straight.policy == "StraightMatched"
    assert heading.heading_error[0] < straight.heading_error[0]
    assert heading.episode_return[0] > straight.episode_return[0]
    rows = summaries_to_json(summaries)
    assert all("heading_error_mean_deg" in r and "return_mean" in r for r in rows)


def test_action_mapping_keeps_the_common_force_and_clips_the_differential() -> None:
    """leg 1 = C + D, leg 2 = C - D (N); D is clipped to the room the common force leaves inside
    the driver range, so C is exactly the commanded stiffness force."""
    env = SteeringEnv(episode_duration=0.2)
    lo, hi = env.force_min, env.force_max
    action = np.array([-1.0, 0.0, 0.9, 1.0, 1.0, 0.5, -1.0, -1.0])
    common, differential = env.leg_commands(action)
    assert np.allclose(common, [lo, 0.5 * (lo + hi), lo + 0.95 * (hi - lo), hi])
    assert np.allclose(differential, [0.0, 10.0, -min(20.0, hi - common[2]), 0.0])
    env.reset(seed=0)
    _, _, _, _, info = env.step(action.astype(np.float32))
    legs = env._command.forces
    assert np.allclose(legs[:, 0], common + differential) and np.allclose(legs[:, 1], common - differential)
    assert np.all(legs >= lo) and np.all(legs <= hi)
    assert np.allclose(info["force_command"], common)
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        env.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(ValueError, match="differential_range"):
        SteeringEnv(differential_range=60.0)


def test_targets_observation_and_info() -> None:
    """Targets are piecewise constant within ±90°, switching on step boundaries; the observation
    carries sin/cos of target - heading; info's heading error is that angle wrapped."""
    rng = np.random.default_rng(0)
    times, targets = random_target_profile(rng, 60.0, (5.0, 10.0), math.pi / 2, 0.1)
    assert times[0] == 0.0 and np.all(np.diff(times) >= 5.0 - 1e-9) and np.all(np.abs(targets) <= math.pi / 2)
    assert np.allclose(np.round(times / 0.1) * 0.1, times)
    env = SteeringEnv(episode_duration=2.0)
    obs, info = env.reset(seed=1)
    sl = env.observation_layout["heading_error"]
    assert obs.shape == (26,) and env.observation_space.contains(obs)
    error = info["target_heading"] - info["heading"]
    assert np.allclose(obs[sl], [math.sin(error), math.cos(error)], atol=1e-6)
    assert info["heading_error"] == pytest.approx(wrap_angle(error))
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    action = StraightMatched(env)(obs)
    obs, reward, _, _, info = env.step(action)
    assert {"heading", "target_heading", "speed_along_target", "force_differential_command"} <= set(info)
    assert reward == pytest.approx(info["speed_along_target"] - 0.1 * info["drive_power"])


def test_rerun_recording_of_a_steering_episode_has_the_path_and_the_target_heading(tmp_path) -> None:
    """render_mode="rerun": the .rrd holds the head path and, per step, an arrow at the head along
    the target heading (unit direction (cos, sin) of info["target_heading"]) and the heading series."""
    from fishsim.viz import read_recording

    env = gym.make(ENV_ID, episode_duration=1.0, render_mode="rerun", rerun_path=str(tmp_path / "steer.rrd"))
    obs, info = env.reset(seed=2, options={"target_headings": ([0.0, 0.5], [0.3, -0.4])})
    policy = HeadingController(env)
    targets = [info["target_heading"]]
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        targets.append(info["target_heading"])
        if terminated or truncated:
            break
    env.close()
    rec = read_recording(tmp_path / "steer.rrd")
    assert "/fish/path/head" in rec and "/fish/target_heading" in rec and "/series/motion/heading" in rec
    arrows = rec["/fish/target_heading"]
    assert len(arrows["sim_time"]) == len(targets) == 11
    vectors = np.array([row[0] for row in arrows["Arrows2D:vectors"]])
    angles = np.arctan2(vectors[:, 1], vectors[:, 0])
    assert np.allclose(angles, targets, atol=1e-6)
    assert set(np.round(angles, 6)) == {0.3, -0.4}


def test_turning_response_is_antisymmetric_and_its_radius_is_speed_over_yaw_rate() -> None:
    """fishsim.experiments.turning (the figure's data): ±10 N at 1.9 Hz turn counter-clockwise /
    clockwise at rates equal within 2 %, radius = speed / |yaw rate| exactly, and the mean module
    angle has the opposite sign of the differential."""
    from fishsim.experiments.turning import turning_response

    minus, plus = turning_response(1.9, (-10.0, 10.0), duration=8.0, settle=3.0)
    assert plus.yaw_rate > 0.1 and minus.yaw_rate < -0.1
    assert abs(plus.yaw_rate + minus.yaw_rate) < 0.02 * plus.yaw_rate
    assert plus.radius == pytest.approx(plus.speed / plus.yaw_rate, rel=1e-12)
    assert plus.mean_module_angle < 0 < minus.mean_module_angle
    with pytest.raises(ValueError, match="force range"):
        turning_response(1.9, (60.0,))


def test_cli_evaluate_steering_json(capsys) -> None:
    """``fishsim evaluate --env fishsim/Steering-v0 --json``: HeadingController and StraightMatched
    rows with ``return_mean`` and ``heading_error_mean_deg``; a stiffness baseline is refused."""
    import json

    from fishsim.cli import main

    assert main(["evaluate", "--env", ENV_ID, "--episodes", "1", "--duration", "0.5", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["policy"] for r in rows] == ["HeadingController", "StraightMatched"]
    assert all(np.isfinite(r["return_mean"]) and 0 <= r["heading_error_mean_deg"] <= 180 for r in rows)
    assert main(["evaluate", "--env", ENV_ID, "--policy", "fixed"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fishsim: error:") and "heading, straight" in err and err.count("\n") == 1


def test_steering_vector_env_with_episodes_of_different_target_counts() -> None:
    """make_vec of Steering-v0 (its vector entry point): sub-envs whose episodes have different
    numbers of targets still reset and step; info["target_profile"] is one TargetProfile per env."""
    from envs.steering import TargetProfile

    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", episode_duration=30.0)
    _, info = vec.reset(seed=[0, 3])
    profiles = info["target_profile"]
    assert all(isinstance(p, TargetProfile) for p in profiles)
    assert len({len(p.times) for p in profiles}) > 1, [p.times for p in profiles]
    vec.step(np.zeros((2, 8), dtype=np.float32))
    vec.close()


def test_report_heading_and_evaluate_a_steering_policy_file(tmp_path, capsys) -> None:
    """A Steering-v0 policy file (random weights, 26 -> 8) runs beside HeadingController in
    ``fishsim evaluate --policy-file`` and in ``python -m envs.report heading``."""
    from envs import report
    from envs.policy_file import MLPPolicy
    from fishsim.cli import main

    rng = np.random.default_rng(0)
    policy = MLPPolicy((rng.normal(size=(26, 8)).astype(np.float32) * 0.1,), (np.zeros(8, dtype=np.float32),),
                       np.zeros(26), np.ones(26), 10.0, 1e-8, "tanh", ENV_ID, {"episode_duration": 0.5}, "Random")
    path = policy.save(tmp_path / "steer.npz")
    assert main(["evaluate", "--policy-file", str(path), "--episodes", "1", "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)
    assert [r["policy"] for r in rows] == ["HeadingController", "StraightMatched", "Random"]
    assert all("heading_error_mean_deg" in r for r in rows)
    assert report.main(["heading", "--policy-file", str(path), "--out", str(tmp_path / "h.png"), "--seed", "1"]) == 0
    assert (tmp_path / "h.png").stat().st_size > 10_000
