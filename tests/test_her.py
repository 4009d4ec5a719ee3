"""SB3's HerReplayBuffer over the goal-conditioned env as the suite builds it: relabelled rewards are the env's own
step rewards where the goal is left as it was, and a buffer that drops the step infos is refused, not trusted."""

import numpy as np
import pytest
from stable_baselines3 import HerReplayBuffer

from magbot_rl.config import CONFIGS, ConfigError, load_config
from magbot_rl.experts import expert_for
from magbot_rl.training import build_vec_env, her_buffer_kwargs

CONFIG = CONFIGS / "pickplace_her.yaml"


def _expert_buffer(config, copy_info_dict=None, episodes=2):
    """A HerReplayBuffer filled by the scripted expert, and the step rewards the env returned."""
    venv = build_vec_env(config, seed=0, monitor_dir=None, n_envs=1)
    kwargs = her_buffer_kwargs(config) | ({} if copy_info_dict is None else {"copy_info_dict": copy_info_dict})
    buffer = HerReplayBuffer(1000, venv.observation_space, venv.action_space, env=venv, **kwargs)
    expert = expert_for(venv.envs[0])
    obs, step_rewards = venv.reset(), []
    for _ in range(episodes):
        expert.reset()
        done = False
        while not done:
            action = expert({k: v[0] for k, v in obs.items()})[None]
            next_obs, reward, dones, infos = venv.step(action)
            done = bool(dones[0])
            stored = {k: v.copy() for k, v in next_obs.items()}
            if done:  # what SB3's off-policy algorithms store: the episode's last observation, not the next reset's
                for k, v in infos[0]["terminal_observation"].items():
                    stored[k][0] = v
            buffer.add(obs, stored, action, reward, dones, infos)
            step_rewards.append(float(reward[0]))
            obs = next_obs
    return buffer, np.array(step_rewards)


def _relabelled_with_unchanged_goals(buffer, monkeypatch):
    """Rewards of HER's own relabelling path, with each transition's goal "relabelled" to the goal it had."""
    monkeypatch.setattr(buffer, "_sample_goals", lambda b, e: buffer.observations["desired_goal"][b, e])
    n = buffer.size()
    return buffer._get_virtual_samples(np.arange(n), np.zeros(n, dtype=int)).rewards.numpy().ravel()


def test_her_rewards_for_unchanged_goals_are_the_step_rewards(monkeypatch):
    config = load_config(CONFIG)
    buffer, step_rewards = _expert_buffer(config)
    assert buffer.copy_info_dict  # the suite's default
    # Pick-and-place episodes: the goal-independent terms (reach, time, ...) are far from zero, so dropping them
    # would show.
    assert np.ptp(step_rewards) > 0.5
    np.testing.assert_allclose(_relabelled_with_unchanged_goals(buffer, monkeypatch), step_rewards, atol=1e-6)
    samples = buffer.sample(64)  # real and relabelled transitions together, as training draws them
    assert samples.rewards.shape == (64, 1) and samples.rewards.isfinite().all()


def test_her_without_the_step_infos_is_refused(monkeypatch):
    # SB3's default, copy_info_dict=False, hands compute_reward empty infos: no release, no goal-independent terms.
    buffer, _ = _expert_buffer(load_config(CONFIG), copy_info_dict=False, episodes=1)
    with pytest.raises(ValueError, match=r"lack 'released'.*copy_info_dict=True"):
        _relabelled_with_unchanged_goals(buffer, monkeypatch)
    with pytest.raises(ConfigError, match=r"'algorithm.her.copy_info_dict': must be true"):
        load_config(CONFIG, ["algorithm.her.copy_info_dict=false"])
