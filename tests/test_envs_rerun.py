"""render_mode="rerun": the env logs its own episodes to Rerun through fishsim.viz."""

from __future__ import annotations

import numpy as np
import pytest

from envs.stiffness_scheduling import StiffnessSchedulingEnv
from fishsim.body import build_model, default_fish
from fishsim.drive import AngleDrive, FrequencyProfile
from fishsim.hydro import FluidSpec
from fishsim.schedule import ActuatorBank, LinearDriverSpec
from fishsim.sim import Simulator
from fishsim.viz import OutputPathError, read_recording


@pytest.fixture(scope="module")
def fish_model():
    return build_model(default_fish(4, "free"))


def _episode(env: StiffnessSchedulingEnv, action: np.ndarray, seed: int = 0):
    obs, _ = env.reset(seed=seed)
    observations, rewards, states = [obs], [], [(env.time, env.state)]
    while True:
        obs, r, term, trunc, _ = env.step(action)
        observations.append(obs)
        rewards.append(r)
        states.append((env.time, env.state))
        if term or trunc:
            return np.array(observations), np.array(rewards), states


def test_rerun_episode_has_the_env_joint_angles(tmp_path, fish_model) -> None:
    """After a 0.5 s episode (dt 4 ms, 50 Hz: every 5th RK4 step) the .rrd exists and
    /series/joint_angle has one row per logged sample: 25 samples at 0, 0.02, ..., 0.48 s and the
    final state at 0.5 s. Rows at the control steps equal the env's joint angles exactly (Rerun
    stores scalars as float64), and every row equals fishsim.sim.Simulator's run of the same
    episode (constant action = the initial one, so the drivers stay settled) to 1e-9 rad, the
    tolerance of tests/test_envs.py's step-for-step check (only the step-splitting summation
    order differs; a frequency switch falls inside a step at 0.203 s)."""
    profile = FrequencyProfile((0.0, 0.203), (2.0, 2.4))
    path = tmp_path / "episode.rrd"
    env = StiffnessSchedulingEnv(fish_model, frequency_profile=profile, episode_duration=0.5, reset_noise_scale=0.0,
                                 initial_action=0.25, render_mode="rerun", rerun_path=path)
    _, _, states = _episode(env, np.full(4, 0.25, dtype=np.float32))
    assert path.is_file() and env.last_recording is not None and env.last_recording.path == path
    assert env.render() is None
    series = read_recording(path)["/series/joint_angle"]
    times = np.asarray(series["sim_time"])
    values = np.asarray(series["Scalars:scalars"], dtype=float)
    np.testing.assert_allclose(times, np.r_[np.arange(25) * 0.02, 0.5], atol=1e-9)
    assert values.shape == (26, 4)
    for t, state in states:
        row = int(np.argmin(np.abs(times - t)))
        assert abs(times[row] - t) < 1e-9
        np.testing.assert_array_equal(values[row], state[4:8])
    bank = ActuatorBank(LinearDriverSpec(force_min=10.0, force_max=100.0), 4)
    tr = Simulator(fish_model, fluid=FluidSpec(), drive=AngleDrive(0.3, profile), forces=env.action_to_force(0.25),
                   actuators=bank, dt=4e-3).run(0.5, record_every=5)
    np.testing.assert_allclose(tr.t, times, atol=1e-9)
    np.testing.assert_allclose(tr.joint_angle, values, atol=1e-9)
    env.close()


def test_rerun_does_not_change_the_episode(tmp_path, fish_model) -> None:
    """Recording evaluates extra records but must not touch the simulation: observations and
    rewards are bit-identical with and without render_mode="rerun" (random actions, seed 2)."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.8, 0.8, (6, 4)).astype(np.float32)
    results = []
    for kwargs in ({}, {"render_mode": "rerun", "rerun_path": tmp_path / "a.rrd"}):
        env = StiffnessSchedulingEnv(fish_model, episode_duration=0.6, **kwargs)
        obs, _ = env.reset(seed=2)
        seen, rewards = [obs], []
        for a in actions:
            obs, r, *_ = env.step(a)
            seen.append(obs)
            rewards.append(r)
        results.append((np.array(seen), np.array(rewards)))
        env.close()
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_rerun_episode_numbers_and_unfinished_episodes(tmp_path, fish_model) -> None:
    """"{episode}" in the path gives one file per episode; an episode cut short by reset() or
    close() is logged up to its current state (0.2 s: samples 0..0.2 s, 11 rows)."""
    pattern = tmp_path / "ep{episode}.rrd"
    env = StiffnessSchedulingEnv(fish_model, episode_duration=1.0, render_mode="rerun", rerun_path=pattern)
    for _ in range(2):
        env.reset(seed=0)
        env.step(np.zeros(4, dtype=np.float32))
        env.step(np.zeros(4, dtype=np.float32))
    env.close()
    for k in (0, 1):
        times = read_recording(tmp_path / f"ep{k}.rrd")["/series/joint_angle"]["sim_time"]
        np.testing.assert_allclose(times, np.arange(11) * 0.02, atol=1e-9)
    assert not (tmp_path / "ep2.rrd").exists()


def test_rerun_stream_gets_episodes_one_after_another(tmp_path, fish_model) -> None:
    """A RecordingStream (fishsim.viz.open_recording) gets both episodes, the second starting one
    dt after the first ended (0.2 s + 4 ms), and is left open for the caller."""
    from fishsim.viz import close_recording, open_recording

    path = tmp_path / "stream.rrd"
    stream = open_recording(path)
    env = StiffnessSchedulingEnv(fish_model, episode_duration=0.2, render_mode="rerun", rerun_path=stream)
    for seed in (0, 1):
        _episode(env, np.zeros(4, dtype=np.float32), seed)
    env.close()
    close_recording(stream)
    times = np.asarray(read_recording(path)["/series/joint_angle"]["sim_time"])
    expected = np.arange(11) * 0.02
    np.testing.assert_allclose(times, np.r_[expected, expected + 0.204], atol=1e-9)


def test_rerun_bad_arguments(tmp_path, fish_model) -> None:
    with pytest.raises(OutputPathError, match=r"must end in \.rrd"):
        StiffnessSchedulingEnv(fish_model, render_mode="rerun", rerun_path=tmp_path / "episode.txt")
    with pytest.raises(OutputPathError, match="does not exist"):
        StiffnessSchedulingEnv(fish_model, render_mode="rerun", rerun_path=tmp_path / "missing" / "e.rrd")
    with pytest.raises(ValueError, match="only used with render_mode='rerun'"):
        StiffnessSchedulingEnv(fish_model, rerun_path=tmp_path / "e.rrd")
    with pytest.raises(ValueError, match="rerun_rate_hz"):
        StiffnessSchedulingEnv(fish_model, render_mode="rerun", rerun_path=tmp_path / "e.rrd", rerun_rate_hz=0)
    with pytest.raises(ValueError, match="render_mode must be"):
        StiffnessSchedulingEnv(fish_model, render_mode="human")
