"""``pherl.pettingzoo.parallel_env`` of a ``kind: signals`` config on RESCO grid4x4 (the
sumo-rl 1.4.5 package's network; ``scripts/test`` fetches it and sets
``PHERL_SUMO_RL_NETS``, and these tests fail without it): sumo-rl's agent ids and spaces,
PettingZoo's own ``parallel_api_test``, a whole episode with masks that follow min green,
and bad input raising ``ConfigError`` with the key."""

import os
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import pherl
from pherl.pettingzoo import SignalsParallelEnv, parallel_env


def grid4x4_config(tmp_path, extra=""):
    nets = os.environ.get("PHERL_SUMO_RL_NETS")
    assert nets, "PHERL_SUMO_RL_NETS: the sumo-rl networks (scripts/test runs scripts/fetch-sumo-rl-nets)"
    cfg = Path(nets) / "RESCO" / "grid4x4" / "grid4x4.sumocfg"
    assert cfg.is_file(), cfg
    p = tmp_path / "signals.yaml"
    p.write_text(f"scenario:\n  kind: signals\n  net: {cfg}\n{extra}")
    return p


def test_grid4x4_has_sumo_rls_agents_and_spaces(tmp_path):
    env = parallel_env(grid4x4_config(tmp_path))
    assert isinstance(env, SignalsParallelEnv)
    assert env.possible_agents == [f"{c}{k}" for c in "ABCD" for k in range(4)]
    for a in env.possible_agents:
        assert env.observation_space(a).shape == (33,)
        assert env.action_space(a).n == 8


def test_pettingzoos_parallel_api_test_passes(tmp_path):
    parallel_api_test(parallel_env(grid4x4_config(tmp_path, "  num_seconds: 600\n")), num_cycles=200)


def test_a_whole_episode_with_masks_that_follow_min_green(tmp_path):
    env = parallel_env(grid4x4_config(tmp_path))
    obs, infos = env.reset(seed=3)
    steps = 0
    while env.agents:
        for a in env.agents:
            o, mask = obs[a], infos[a]["action_mask"]
            assert o.dtype == np.float32 and ((o >= 0) & (o <= 1)).all()
            green = int(np.argmax(o[:8]))
            if o[8] == 0:  # min green not passed: only the current green
                assert mask.tolist() == [int(k == green) for k in range(8)]
            else:
                assert mask.all()
        actions = {a: env.action_space(a).sample(infos[a]["action_mask"]) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        steps += 1
    assert steps == 720
    assert all(truncs.values()) and not any(terms.values())
    with pytest.raises(RuntimeError):
        env.step({a: 0 for a in env.possible_agents})


def test_bad_signals_input_raises_config_error_naming_the_key(tmp_path):
    with pytest.raises(pherl.ConfigError, match=r"signals\.ts_ids\[0\].*'Z9'"):
        parallel_env(grid4x4_config(tmp_path, "  ts_ids: [Z9]\n"))
    with pytest.raises(pherl.ConfigError, match=r"signals\.min_green"):
        parallel_env(grid4x4_config(tmp_path, "  min_green: -1\n"))
    env = parallel_env(grid4x4_config(tmp_path))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\[0\] \(light A0\)"):
        env.step({a: 9 for a in env.possible_agents})
