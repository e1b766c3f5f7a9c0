"""pherl.rllib's MultiAgentEnv: the env's own logic (agents coming and going, `__all__`,
config errors, pickling). In the main venv, which has plain Ray (for the sweeps) but not
RLlib (it pins its own Gymnasium and needs torch), a stand-in base class is installed under
RLlib's module names; scripts/test runs this file again in the venv of scripts/real-venv
against RLlib's real base class, beside python/tests_real's real RLlib PPO training."""

from __future__ import annotations

import importlib
import pickle
import sys
import types

import numpy as np
import pytest

from pherl_cases import SMALL


@pytest.fixture
def rllib():
    stubbed = []
    try:
        importlib.import_module("ray.rllib.env.multi_agent_env")
    except ImportError:
        class MultiAgentEnv:  # the part of RLlib's base class the env relies on
            def __init__(self):
                pass

        # Only what is missing: a real `ray` (installed for the sweep's cluster test, without
        # RLlib's extras) stays, so its own exit hooks still find it.
        names = ["ray", "ray.rllib", "ray.rllib.env", "ray.rllib.env.multi_agent_env"]
        for n in [n for n in names if n not in sys.modules]:
            sys.modules[n] = types.ModuleType(n)
            stubbed.append(n)
        sys.modules["ray.rllib.env.multi_agent_env"].MultiAgentEnv = MultiAgentEnv
    sys.modules.pop("pherl.rllib", None)
    mod = importlib.import_module("pherl.rllib")
    yield mod
    sys.modules.pop("pherl.rllib", None)
    for n in stubbed:
        sys.modules.pop(n, None)


@pytest.mark.parametrize("kind", list(SMALL))
def test_agents_come_and_go_and_all_is_set_at_the_end(rllib, kind):
    env = rllib.env_creator({"config": SMALL[kind]})
    assert len(env.possible_agents) == env._core.num_slots
    obs, infos = env.reset(seed=1)
    assert env.agents and set(obs) == set(env.agents)
    rng = np.random.default_rng(0)
    steps = 0
    while True:
        acts = {a: int(rng.integers(0, env.action_spaces[a].n)) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        steps += 1
        assert set(infos) <= set(obs)
        assert set(rew) == set(obs) and set(term) - {"__all__"} == set(obs)
        if term["__all__"] or trunc["__all__"]:
            break
        assert env.agents
    assert term["__all__"] and not trunc["__all__"]  # everyone arrived
    assert env.agents == []


def test_truncation_sets_truncateds_all(rllib):
    cfg = (
        "kind: highway\nmax_agents: 30\nmax_steps: 20\ndemand: {vehicles: 30}\n"
        "blockage: {start_time_min: 10, start_time_max: 15}\n"
    )
    env = rllib.PherlMultiAgentEnv({"config": cfg})
    env.reset(seed=0)
    while True:
        obs, rew, term, trunc, infos = env.step({a: 0 for a in env.agents})
        if term["__all__"] or trunc["__all__"]:
            break
    assert trunc["__all__"] and not term["__all__"]
    assert any(trunc[a] for a in obs if a != "__all__")


def test_config_errors_and_pickle(rllib):
    with pytest.raises(ValueError, match="needs `config`"):
        rllib.PherlMultiAgentEnv({})
    with pytest.raises(ValueError, match="unknown env_config keys"):
        rllib.PherlMultiAgentEnv({"config": SMALL["grid"], "copies": 2})
    env = rllib.PherlMultiAgentEnv({"config": SMALL["grid"], "mask_in_obs": True})
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.possible_agents == env.possible_agents
    o, _ = env2.reset(seed=2)
    a = next(iter(o))
    assert env2.observation_spaces[a].contains(o[a])
