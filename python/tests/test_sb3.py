"""pherl.sb3's VecEnv: the wrapper's own logic (same-step auto-reset, terminal observations,
masks, seeding, argument checks, per-sub-env attributes). In the main venv, which has no
Stable-Baselines3 (it needs torch, several GB), a stand-in base class is installed under
SB3's module name, as test_rllib.py does for Ray; scripts/test runs this file again in the
venv of scripts/real-venv against SB3's real base class, beside python/tests_real's
training runs of real SB3 PPO and MaskablePPO."""

from __future__ import annotations

import importlib
import sys
import types

import numpy as np
import pytest

from pherl_cases import SMALL


@pytest.fixture
def sb3():
    stubbed = []
    try:
        importlib.import_module("stable_baselines3.common.vec_env.base_vec_env")
    except ImportError:
        class VecEnv:  # the part of SB3's base class the wrapper relies on
            def __init__(self, num_envs, observation_space, action_space):
                self.num_envs = num_envs
                self.observation_space = observation_space
                self.action_space = action_space

            def step(self, actions):
                self.step_async(actions)
                return self.step_wait()

        names = [
            "stable_baselines3",
            "stable_baselines3.common",
            "stable_baselines3.common.vec_env",
            "stable_baselines3.common.vec_env.base_vec_env",
        ]
        for n in names:
            sys.modules[n] = types.ModuleType(n)
            stubbed.append(n)
        sys.modules["stable_baselines3.common.vec_env.base_vec_env"].VecEnv = VecEnv
    sys.modules.pop("pherl.sb3", None)
    mod = importlib.import_module("pherl.sb3")
    yield mod
    sys.modules.pop("pherl.sb3", None)
    for n in stubbed:
        sys.modules.pop(n, None)


def test_done_slots_report_their_terminal_observation(sb3):
    env = sb3.SB3VecEnv(SMALL["highway"], copies=2, seed=0)
    env.seed(3)
    obs = env.reset()
    assert obs.shape == (env.num_envs, env.observation_space.shape[0])
    finished = 0
    for _ in range(400):
        masks = env.action_masks()
        assert masks.shape == (env.num_envs, env.action_space.n) and masks.any(axis=1).all()
        obs, rew, dones, infos = env.step(np.zeros(env.num_envs, np.int64))
        for n in np.flatnonzero(dones):
            finished += 1
            assert "terminal_observation" in infos[n] and (obs[n] == 0).all()
        if finished > 5:
            break
    assert finished > 5 and rew.dtype == np.float32


def test_bad_calls_are_clear_errors(sb3):
    env = sb3.SB3VecEnv(SMALL["highway"], copies=1)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before action_masks\(\)"):
        env.action_masks()
    with pytest.raises(ValueError, match="seed must be in 0..2"):
        env.seed(-1)
    env.reset()  # the refused seed left nothing behind
    with pytest.raises(ValueError, match=rf"one entry per sub-env \({env.num_envs}\)"):
        env.step_async(np.zeros(env.num_envs + 1, np.int64))
    env.close()
    with pytest.raises(RuntimeError, match="the env is closed"):
        env.reset()


def test_masks_answer_per_sub_env_as_maskable_ppo_asks(sb3):
    # sb3-contrib: `has_attr("action_masks")` says whether masking is supported, and
    # `np.stack(env_method("action_masks"))` is the mask of every sub-env.
    env = sb3.SB3VecEnv(SMALL["highway"], copies=1, seed=0)
    n = env.num_envs
    assert env.has_attr("action_masks") and not env.has_attr("no_such_attribute")
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(200):  # until some rows are masked and some (empty slots) all legal
        full = env.action_masks()
        if (~full).any() and full.all(axis=1).any():
            break
        legal = [rng.choice(np.flatnonzero(row)) for row in full]
        env.step(np.array(legal, np.int64))
    assert (~full).any() and full.all(axis=1).any()
    assert (np.stack(env.env_method("action_masks")) == full).all()
    assert [r.tolist() for r in env.env_method("action_masks", indices=[2, -1])] == [
        full[2].tolist(), full[n - 1].tolist()]
    fns = env.get_attr("action_masks", indices=[0, 5])
    assert [f().tolist() for f in fns] == [full[0].tolist(), full[5].tolist()]
    with pytest.raises(TypeError, match="takes no arguments"):
        env.env_method("action_masks", 1)
    with pytest.raises(NotImplementedError, match="only action_masks is per sub-env"):
        env.env_method("reset")
    env.set_attr("hello", lambda who: f"hi {who}", indices=[1])
    assert env.env_method("hello", "you", indices=[1]) == ["hi you"]


def test_set_attr_honours_indices(sb3):
    env = sb3.SB3VecEnv(SMALL["highway"], copies=1)
    n = env.num_envs
    env.set_attr("note", "a")
    assert env.get_attr("note") == ["a"] * n
    env.set_attr("note", "b", indices=[1, 3])
    got = env.get_attr("note")
    assert got[1] == got[3] == "b" and got.count("b") == 2 and got[0] == "a", got
    assert env.get_attr("note", indices=3) == ["b"]
    assert env.get_attr("note", indices=[-1, 1]) == ["a", "b"]
    env.set_attr("note", "c")  # every sub-env again
    assert env.get_attr("note") == ["c"] * n
    with pytest.raises(IndexError, match=rf"sub-env index {n} out of range"):
        env.set_attr("note", "x", indices=[n])
    with pytest.raises(IndexError, match="out of range"):
        env.get_attr("note", indices=[-n - 1])
    with pytest.raises(TypeError, match="indices"):
        env.get_attr("note", indices=[True])
    assert env.get_attr("note") == ["c"] * n, "a refused call changed nothing"
    with pytest.raises(AttributeError):
        env.get_attr("no_such_attribute", indices=[0])
