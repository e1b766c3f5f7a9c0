"""``pherl/Signals-v0`` (:class:`pherl.signal_env.SignalEnv`): one light of a signals config
as a single-agent Gymnasium env, on the sumo-rl 1.4.5 package's networks (``scripts/test``
fetches them and sets ``PHERL_SUMO_RL_NETS``; these tests fail without it). Gymnasium's own
``check_env`` on the one-light single-intersection network, one light of RESCO grid4x4
while the other 15 run their programs, and the refusals."""

import os
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pherl  # noqa: F401  (registers the ids)
from pherl.signal_env import SignalEnv


def net(*parts):
    nets = os.environ.get("PHERL_SUMO_RL_NETS")
    assert nets, "PHERL_SUMO_RL_NETS: the sumo-rl networks (scripts/test runs scripts/fetch-sumo-rl-nets)"
    p = Path(nets).joinpath(*parts)
    assert p.is_file(), p
    return p


def config(tmp_path, cfg, extra="  num_seconds: 300\n"):
    p = tmp_path / "signals.yaml"
    p.write_text(f"scenario:\n  kind: signals\n  net: {cfg}\n{extra}")
    return p


def single_intersection(tmp_path):
    return config(tmp_path, net("single-intersection", "single-intersection.sumocfg"))


def grid4x4(tmp_path):
    return config(tmp_path, net("RESCO", "grid4x4", "grid4x4.sumocfg"))


def test_check_env_passes_on_a_one_light_network(tmp_path):
    env = gymnasium.make("pherl/Signals-v0", config=single_intersection(tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_an_episode_follows_the_mask_and_ends_by_time(tmp_path):
    env = SignalEnv(single_intersection(tmp_path))
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    steps, total = 0, 0.0
    while True:
        mask = info["action_mask"]
        assert mask.dtype == np.int8 and mask.any()
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample(mask))
        steps += 1
        total += reward
        assert not terminated
        if truncated:
            break
    # 300 s in decisions every 5 s.
    assert 50 <= steps <= 61, steps
    assert total != 0.0
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)


def test_the_same_seed_gives_the_same_episode(tmp_path):
    def run(seed):
        env = SignalEnv(single_intersection(tmp_path))
        obs, info = env.reset(seed=seed)
        out = [obs]
        for k in range(30):
            obs, r, _, _, info = env.step(int(np.flatnonzero(info["action_mask"])[k % int(info["action_mask"].sum())]))
            out.append(obs)
            out.append(np.array([r], dtype=np.float32))
        return np.concatenate(out)

    assert np.array_equal(run(5), run(5))


def test_one_light_of_a_network_learns_while_the_others_run_their_programs(tmp_path):
    cfg = grid4x4(tmp_path)
    with pytest.raises(ValueError, match="ts_id: the config makes 16 lights agents"):
        SignalEnv(cfg)
    env = gymnasium.make("pherl/Signals-v0", config=cfg, ts_id="B2").unwrapped
    assert env.ts_id == "B2"
    # sumo-rl's grid4x4 spaces for a light (as the PettingZoo env's).
    assert env.observation_space.shape == (33,) and env.action_space.n == 8
    obs, info = env.reset(seed=0)
    for _ in range(10):
        obs, *_ , info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert env.observation_space.contains(obs)


def test_bad_ts_id_and_action_are_refused(tmp_path):
    cfg = grid4x4(tmp_path)
    with pytest.raises(pherl.ConfigError, match="ts_ids"):
        SignalEnv(cfg, ts_id="no-such-light")
    with pytest.raises(TypeError, match="ts_id"):
        SignalEnv(cfg, ts_id=3)
    env = SignalEnv(single_intersection(tmp_path))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        env.step(99)
    with pytest.raises(TypeError, match="action"):
        env.step(True)
