"""PettingZoo's own API and seed tests on the three scenarios, with warnings as errors,
plus the slot-agent semantics those tests do not pin down."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

# pettingzoo is a test requirement (requirements-test.txt): a missing one fails here.
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

import pherl  # noqa: E402
from pherl_cases import SCENARIOS, SMALL  # noqa: E402
from pherl.pettingzoo import PherlParallelEnv, parallel_env  # noqa: E402

# The one warning filtered: a scenario with slots that no vehicle fills in an episode
# (more slots than vehicles, or vehicles still waiting at the step limit) ends with
# `agents` empty while those slots never terminated. PettingZoo's test then warns. The
# slots are still `possible_agents` on purpose: that list is fixed for the env's life
# (RLlib and wrappers read it once), and a slot only ever holds one vehicle's agent.
UNUSED_SLOTS = "No agents present but not all possible_agents are terminated or truncated"


def strict():
    """Warnings are errors, except the unused-slots one."""
    cm = warnings.catch_warnings()
    cm.__enter__()
    warnings.simplefilter("error")
    warnings.filterwarnings("ignore", message=UNUSED_SLOTS)
    return cm


@pytest.mark.parametrize("mask_in_obs", [False, True])
@pytest.mark.parametrize("kind", list(SCENARIOS))
def test_parallel_api_test(kind, mask_in_obs):
    cm = strict()
    try:
        parallel_api_test(parallel_env(SCENARIOS[kind], mask_in_obs=mask_in_obs), num_cycles=1000)
    finally:
        cm.__exit__(None, None, None)


@pytest.mark.parametrize("mask_in_obs", [False, True])
@pytest.mark.parametrize("kind", list(SCENARIOS))
def test_parallel_seed_test(kind, mask_in_obs):
    cm = strict()
    try:
        parallel_seed_test(lambda: parallel_env(SCENARIOS[kind], mask_in_obs=mask_in_obs))
    finally:
        cm.__exit__(None, None, None)


def test_unused_slots_warn_only_that_warning():
    """More slots than vehicles: the only warning is the unused-slots one."""
    cfg = "scenario:\n  kind: highway\n  max_agents: 40\n  demand: {vehicles: 25}\n"
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        parallel_api_test(parallel_env(cfg), num_cycles=1000)
    assert {str(x.message) for x in w} == {UNUSED_SLOTS}


def run_checked(env: PherlParallelEnv, seed: int, masked: bool = True):
    """One full episode with PettingZoo's bookkeeping checked by hand, including
    `observation_space(a).contains(obs[a])` (the repository's newer test asserts it)."""
    obs, infos = env.reset(seed=seed)
    assert env.agents, "reset runs the empty steps until the first agent enters"
    assert set(obs) == set(infos) == set(env.agents)
    finished, seen = set(), set(env.agents)
    steps = 0
    while env.agents:
        for a in obs:
            assert env.observation_space(a).contains(obs[a]), (a, obs[a])
            m = infos[a]["action_mask"]
            assert m.dtype == np.int8 and m.shape == (env.action_space(a).n,)
        live = set(env.agents)
        acts = {
            a: env.action_space(a).sample(infos[a]["action_mask"] if masked else None)
            for a in env.agents
        }
        obs, rew, term, trunc, infos = env.step(acts)
        steps += 1
        keys = set(obs)
        assert keys == set(rew) == set(term) == set(trunc) == set(infos)
        new = keys - live
        assert live <= keys, "every agent that acted is in the step's dicts"
        assert not new & seen, "a finished agent never returns"
        for a in new:
            assert not term[a] and not trunc[a] and rew[a] == 0.0
        done = {a for a in keys if term[a] or trunc[a]}
        assert set(env.agents) == keys - done
        assert all(isinstance(r, float) for r in rew.values())
        finished |= done
        seen |= keys
    assert env.pherl_env.episode_done
    return steps, finished


@pytest.mark.parametrize("kind", list(SMALL))
def test_episode_bookkeeping(kind):
    env = parallel_env(SMALL[kind])
    steps, finished = run_checked(env, 3)
    assert finished == set(env.possible_agents)  # small configs fill every slot
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step({})
    # unmasked actions are executed as the neutral one and penalised, not refused
    run_checked(env, 4, masked=False)


def test_mask_in_obs_layout():
    env = parallel_env(SMALL["grid"], mask_in_obs=True)
    obs, _ = env.reset(seed=1)
    a = env.agents[0]
    assert set(obs[a]) == {"observation", "action_mask"}
    assert obs[a]["action_mask"].dtype == np.int8
    assert env.observation_space(a).contains(obs[a])


def test_spaces_are_fixed_and_seeded_per_slot():
    env = parallel_env(SMALL["highway"])
    a = env.possible_agents[5]
    assert env.observation_space(a) is env.observation_space(a)
    assert env.action_space(a) is env.action_space(a)
    env.reset(seed=10)
    x = [env.action_space(a).sample() for _ in range(20)]
    env.reset(seed=10)
    assert [env.action_space(a).sample() for _ in range(20)] == x
    import gymnasium

    ref = gymnasium.spaces.Discrete(3, seed=15)  # seed + slot
    assert [ref.sample() for _ in range(20)] == x


def test_agent_ids_and_metadata():
    env = parallel_env(SCENARIOS["intersection"])
    assert env.possible_agents[:2] == ["intersection_0", "intersection_1"]
    assert len(env.possible_agents) == 200 and env.metadata["name"] == "pherl_intersection_v0"
    assert env.render_mode is None and env.unwrapped is env
    with pytest.raises(ValueError, match="unknown agent"):
        env.reset(seed=0)
        env.step({"nobody": 0})


def test_bad_actions():
    env = parallel_env(SMALL["highway"])
    env.reset(seed=0)
    a = env.agents[0]
    with pytest.raises(TypeError, match="must be an integer"):
        env.step({a: 1.5})
    with pytest.raises(ValueError, match=rf"the action of '{a}' must be in 0..2, got 3"):
        env.step({a: 3})
    with pytest.raises(ValueError, match=rf"the action of '{a}' must be in 0..2, got {2**70}"):
        env.step({a: 2**70})
    with pytest.raises(TypeError, match="actions must be a dict of agent name to action, got list"):
        env.step([0, 1])
    env.step({a: np.int64(1)})


def test_bad_adapter_arguments():
    with pytest.raises(TypeError, match="mask_in_obs must be a bool, got str"):
        parallel_env(SMALL["highway"], mask_in_obs="no")
    env = parallel_env(SMALL["highway"])
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
        env.step({})
    with pytest.raises(TypeError, match="seed must be an integer or None, got float"):
        env.reset(seed=1.5)


def test_numpy_seed_resets_like_a_python_int():
    a, b = parallel_env(SMALL["highway"]), parallel_env(SMALL["highway"])
    oa, _ = a.reset(seed=np.int64(5))
    ob, _ = b.reset(seed=5)
    assert a.agents == b.agents and all((oa[k] == ob[k]).all() for k in ob)
    assert a.episode_seed == 5 and a.action_space(a.possible_agents[0]).sample() == b.action_space(
        b.possible_agents[0]
    ).sample()


def test_state():
    env = parallel_env(SCENARIOS["grid"])
    env.reset(seed=2)
    s = env.state()
    assert env.state_space.contains(s) and s.shape == env.state_space.shape == (12,)
    env.step({a: 1 for a in env.agents})
    assert env.state_space.contains(env.state())


def test_unseeded_resets_follow_the_last_seed():
    a, b = parallel_env(SMALL["highway"]), parallel_env(SMALL["highway"])
    a.reset(seed=5)
    b.reset(seed=5)
    oa, _ = a.reset()
    ob, _ = b.reset()
    assert a.episode_seed == b.episode_seed == pherl.episode_seed(5, 0, 1)
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)


def test_pickle():
    env = parallel_env(SMALL["grid"], mask_in_obs=True, name="g")
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.possible_agents == env.possible_agents and env2.possible_agents[0] == "g_0"
    o1, _ = env.reset(seed=3)
    o2, _ = env2.reset(seed=3)
    assert o1.keys() == o2.keys()


@pytest.mark.parametrize("kind", list(SCENARIOS))
def test_aec_api_test_through_parallel_to_aec(kind):
    from pettingzoo.test import api_test
    from pettingzoo.utils.conversions import parallel_to_aec

    cm = strict()
    try:
        api_test(parallel_to_aec(parallel_env(SCENARIOS[kind], mask_in_obs=True)), num_cycles=300)
    finally:
        cm.__exit__(None, None, None)


@pytest.mark.parametrize("mask_in_obs", [False, True])
@pytest.mark.parametrize("kind", list(SMALL))
def test_dicts_equal_the_batch_arrays(kind, mask_in_obs):
    """Every step's dicts hold exactly the batch API's rows of the same episode (a
    `pherl.Env` stepped alongside with the same actions, the empty steps included),
    with the dtypes of the spaces; what an earlier step returned is never changed by a
    later one (the dicts' arrays are new every step). The actions alternate between
    the Rust reading of a plain dict (Python and NumPy ints) and the Python one (a
    non-dict mapping)."""
    from types import MappingProxyType

    env = parallel_env(SMALL[kind], mask_in_obs=mask_in_obs)
    ref = pherl.Env(SMALL[kind])
    ids = env.possible_agents
    neutral = np.full(ref.num_slots, ref.neutral_action, np.int64)
    rng = np.random.default_rng(3)

    def snap():
        return {k: getattr(ref, k).copy() for k in (
            "obs", "action_mask", "action_pheromone", "reward", "terminated", "truncated")}

    def skip_empty():
        while not ref.episode_done and not ref.active.any():
            ref.step(neutral)

    def check(obs, infos, rows, arrays, rewards=None):
        names = [ids[s] for s in rows]
        for s, a in zip(rows, names):
            o = obs[a]["observation"] if mask_in_obs else obs[a]
            m = infos[a]["action_mask"]
            assert o.dtype == np.float32 and m.dtype == np.int8
            assert np.array_equal(o, arrays["obs"][s])
            assert np.array_equal(m, arrays["action_mask"][s])
            assert np.array_equal(infos[a]["action_pheromone"], arrays["action_pheromone"][s])
            if mask_in_obs:
                assert np.array_equal(obs[a]["action_mask"], arrays["action_mask"][s])
            if rewards is not None:
                r, te, tr = rewards
                assert type(r[a]) is float and r[a] == float(arrays["reward"][s])
                assert te[a] is bool(arrays["terminated"][s])
                assert tr[a] is bool(arrays["truncated"][s])
        return names

    kept = []
    steps = 0
    for seed in (5, 6):
        obs, infos = env.reset(seed=seed)
        ref.reset(seed)
        skip_empty()
        rows = list(np.flatnonzero(ref.active))
        names = check(obs, infos, rows, snap())
        assert list(obs) == list(infos) == names == env.agents
        while env.agents:
            acts = rng.integers(0, ref.action_count, ref.num_slots)
            d = {a: int(acts[ids.index(a)]) for a in env.agents}
            if steps % 3 == 1:
                d = {a: np.int64(v) for a, v in d.items()}
            if steps % 3 == 2:
                d = MappingProxyType(d)
            steps += 1
            batch_acts = np.full(ref.num_slots, ref.neutral_action, np.int64)
            for a, v in d.items():
                batch_acts[ids.index(a)] = v
            obs, r, te, tr, infos = env.step(d)
            ref.step(batch_acts)
            rows = list(np.flatnonzero(ref.active | ref.terminated | ref.truncated))
            names = check(obs, infos, rows, snap(), (r, te, tr))
            gap = not ref.episode_done and not ref.active.any()
            skip_empty()  # agents that appear after empty steps join the dicts, reward 0
            new_names = check(obs, infos, list(np.flatnonzero(ref.active)), snap()) if gap else []
            for a in new_names:
                assert r[a] == 0.0 and te[a] is False and tr[a] is False
            assert list(obs) == list(r) == list(te) == list(tr) == list(infos)
            assert list(obs) == names + new_names
            assert env.agents == [ids[s] for s in np.flatnonzero(ref.active)]
            if steps % 7 == 0 and not mask_in_obs:
                kept.append((obs, [x.copy() for x in obs.values()]))
    assert steps > 50
    for obs, copies in kept:
        for x, c in zip(obs.values(), copies):
            assert np.array_equal(x, c)  # not overwritten by later steps
