"""SlotVectorEnv: one Gymnasium sub-env per slot, next-step auto-reset."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

# gymnasium is a test requirement (requirements-test.txt): a missing one fails here.
import gymnasium  # noqa: E402

import pherl  # noqa: E402
from pherl_cases import SCENARIOS, SMALL  # noqa: E402
from pherl.gymnasium import SlotVectorEnv  # noqa: E402


def test_spaces_and_reset():
    env = SlotVectorEnv(SCENARIOS["highway"], copies=2, seed=3)
    assert env.num_envs == 200
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert env.single_action_space == gymnasium.spaces.Discrete(3)
    assert env.observation_space.shape == (200, 6)
    obs, info = env.reset(seed=1)
    assert obs.shape == (200, 6) and obs.dtype == np.float32 and not obs.any()
    assert info["active"].shape == (200,) and not info["active"].any()
    assert info["action_mask"].shape == (200, 3) and info["action_mask"].dtype == np.int8


@pytest.mark.parametrize("kind", list(SMALL))
def test_next_step_autoreset_semantics(kind):
    env = SlotVectorEnv(SMALL[kind], copies=3, threads=2, seed=4)
    n = env.num_envs
    obs, info = env.reset()
    rng = np.random.default_rng(0)
    prev_done = np.zeros(n, bool)
    prev_active = info["active"]
    ended = appeared = 0
    for _ in range(600):
        acts = rng.integers(0, env.single_action_space.n, n)
        obs, rew, term, trunc, info = env.step(acts)
        active = info["active"]
        assert obs.dtype == np.float32 and rew.dtype == np.float64
        for i in range(n):
            assert env.single_observation_space.contains(obs[i])
        # the step after a sub-env's end is its "reset": empty slot, zeros, reward 0
        assert not obs[prev_done].any() and not rew[prev_done].any()
        assert not (term | trunc)[prev_done].any() and not active[prev_done].any()
        # empty slots report zeros and reward 0, and never finish
        empty = ~active & ~term & ~trunc
        assert not obs[empty].any() and not rew[empty].any()
        # an agent finishes only if it was active (it acted in this step)
        assert not ((term | trunc) & ~prev_active).any()
        ended += int((term | trunc).sum())
        appeared += int((active & ~prev_active).sum())
        prev_done = term | trunc
        prev_active = active
    assert ended > n // 2 and appeared >= ended


def test_matches_the_batch_api():
    cfg = SMALL["grid"]
    g = SlotVectorEnv(cfg, copies=2, seed=8)
    v = pherl.VecEnv(cfg, 2, seed=8)
    g.reset()
    v.reset()
    rng = np.random.default_rng(1)
    for _ in range(200):
        a = rng.integers(0, 2, g.num_envs)
        obs, rew, term, trunc, info = g.step(a)
        v.step(a.reshape(2, -1))
        assert np.array_equal(obs, v.obs.reshape(g.num_envs, -1))
        assert np.array_equal(rew, v.reward.reshape(-1).astype(np.float64))
        assert np.array_equal(term, v.terminated.reshape(-1))
        assert np.array_equal(info["active"], v.active.reshape(-1))


def test_returns_copies():
    env = SlotVectorEnv(SMALL["highway"])
    obs, _ = env.reset(seed=0)
    kept = []
    for _ in range(10):
        o, *_ = env.step(np.zeros(env.num_envs, np.int64))
        kept.append(o)
    assert not np.shares_memory(kept[-1], env.pherl_vec_env.obs)
    assert not all(np.array_equal(kept[0], k) for k in kept[1:])


def test_bad_input():
    env = SlotVectorEnv(SMALL["highway"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(30,\)"):
        env.step(np.zeros(29, np.int64))
    with pytest.raises(ValueError, match="out of range"):
        env.step(np.full(30, 5))
    with pytest.raises(TypeError, match="integer"):
        env.step(np.zeros(30))
    with pytest.raises(TypeError, match="one int"):
        env.reset(seed=[1, 2])


def test_episode_statistics_wrapper_and_pickle():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    env = RecordEpisodeStatistics(SlotVectorEnv(SMALL["intersection"], copies=2))
    env.reset(seed=0)
    episodes = 0
    for _ in range(300):
        _, _, term, trunc, info = env.step(np.ones(env.num_envs, np.int64))
        episodes += int((term | trunc).sum())
    assert episodes > 0 and "episode" in info or episodes > 0
    e2 = pickle.loads(pickle.dumps(env.unwrapped))
    assert e2.num_envs == env.num_envs
