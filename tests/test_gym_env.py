from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import findrl  # noqa: F401 - registers findrl/Find-v0
from findrl.experiment.gym_env import FindGymEnv


@pytest.fixture(scope="module")
def gym_env(study_task, study_simulator):
    return FindGymEnv(study_task, simulator=study_simulator)


def test_passes_gymnasiums_checker(gym_env):
    check_env(gym_env, skip_render_check=True)


def test_episode_with_mask_in_info(gym_env):
    obs, info = gym_env.reset(seed=1)
    assert obs.shape == gym_env.observation_space.shape and obs.dtype == np.float32
    mask = info["action_mask"]
    assert mask.shape == (gym_env.action_space.n,) and mask.dtype == bool and not mask.all()
    total, steps, done = 0.0, 0, False
    rng = np.random.default_rng(0)
    while not done:
        allowed = np.flatnonzero(info["action_mask"])
        obs, reward, terminated, truncated, info = gym_env.step(int(rng.choice(allowed)))
        assert info["precondition_violation"] is False
        total += reward
        steps += 1
        done = terminated or truncated
    assert 1 <= steps <= 20 and total >= -20 - 2


def test_same_seed_same_episode(gym_env):
    def run():
        obs, _ = gym_env.reset(seed=5)
        out = [obs]
        for a in (1, 2, 8, 10, 1):
            out.append(gym_env.step(a)[0])
        return np.stack(out)

    assert np.array_equal(run(), run())


def test_bad_action_is_refused(gym_env):
    gym_env.reset(seed=0)
    with pytest.raises(ValueError, match="outside Discrete"):
        gym_env.step(999)


def test_make_by_id_trains_and_caches_the_default_simulator():
    env = gymnasium.make("findrl/Find-v0")
    obs, info = env.reset(seed=0)
    assert obs.shape == (30,) and "action_mask" in info
    env.close()
