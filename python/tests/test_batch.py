"""The batch API: arrays overwritten in place, Env / VecEnv agreement, seeds, threads,
pickling and the spec."""

from __future__ import annotations

import pickle
import threading

import numpy as np
import pytest

import pherl
from pherl_cases import SCENARIOS, SMALL


def random_episode(env: pherl.Env, seed: int, policy_seed: int = 0):
    """Runs one episode with uniformly random actions on active slots; returns per-step
    copies of every array."""
    rng = np.random.default_rng(policy_seed)
    env.reset(seed)
    rows = []
    while True:
        rows.append(
            tuple(
                getattr(env, k).copy()
                for k in ("obs", "action_mask", "action_pheromone", "active", "reward",
                          "terminated", "truncated")
            )
        )
        if env.episode_done:
            break
        a = rng.integers(0, env.action_count, env.num_slots)
        env.step(np.where(env.active, a, env.neutral_action))
    return rows


@pytest.mark.parametrize("kind", list(SMALL))
def test_arrays_are_persistent_and_overwritten(kind):
    env = pherl.Env(SMALL[kind])
    obs = env.obs
    assert env.obs is obs  # the same object on every access
    env.reset(1)
    before = obs.copy()
    steps = 0
    while not env.active.any() or steps < 3:
        env.step(np.full(env.num_slots, env.neutral_action))
        steps += 1
    # the same array object, written in place
    assert np.shares_memory(env.obs, obs)
    assert not np.array_equal(before, obs)
    assert env.obs.dtype == np.float32 and env.obs.shape == (env.num_slots, env.obs_dim)
    assert env.action_mask.dtype == np.int8
    assert env.active.dtype == np.bool_ and env.reward.dtype == np.float32
    # rows of empty slots are zero
    empty = ~(env.active | env.terminated | env.truncated)
    assert not env.obs[empty].any()


@pytest.mark.parametrize("kind", list(SMALL))
def test_same_seed_same_episode(kind):
    a = random_episode(pherl.Env(SMALL[kind]), 7)
    b = random_episode(pherl.Env(SMALL[kind]), 7)
    assert len(a) == len(b) > 1
    for ra, rb in zip(a, b):
        for x, y in zip(ra, rb):
            assert x.dtype == y.dtype and np.array_equal(x, y)
    c = random_episode(pherl.Env(SMALL[kind]), 8)
    assert len(c) != len(a) or any(not np.array_equal(x[0], y[0]) for x, y in zip(a, c))


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_vec_env_copies_are_env_episodes(threads):
    """Copy i of a VecEnv with base seed b runs Env episodes on episode_seed(b, i, e),
    whatever the thread count, and auto-resets on the step after episode_done."""
    cfg = SMALL["intersection"]
    k = 3
    v = pherl.VecEnv(cfg, k, threads=threads, seed=11)
    s, n_act = v.num_slots, v.action_count
    rng = np.random.default_rng(5)
    v.reset()
    assert v.just_reset.all() and not v.episode_done.any()
    envs = [pherl.Env(cfg) for _ in range(k)]
    episode = [0] * k
    for i, e in enumerate(envs):
        e.reset(pherl.episode_seed(11, i, 0))
    resets = 0
    for _ in range(700):
        acts = np.where(v.active, rng.integers(0, n_act, (k, s)), v.neutral_action)
        done_before = v.episode_done.copy()
        v.step(acts)
        for i, e in enumerate(envs):
            if done_before[i]:
                episode[i] += 1
                e.reset(pherl.episode_seed(11, i, episode[i]))
                assert v.just_reset[i]
                resets += 1
            else:
                e.step(acts[i])
                assert not v.just_reset[i]
            assert np.array_equal(v.obs[i], e.obs)
            assert np.array_equal(v.reward[i], e.reward)
            assert np.array_equal(v.active[i], e.active)
            assert np.array_equal(v.terminated[i], e.terminated)
            assert np.array_equal(v.truncated[i], e.truncated)
            assert np.array_equal(v.action_mask[i], e.action_mask)
            assert v.episode_done[i] == e.episode_done
            assert v.step_count[i] == e.step_count
        # rows of slots that are not live are zero (Rust writes only what changed)
        dead = ~(v.active | v.terminated | v.truncated)
        assert not v.obs[dead].any() and not v.action_mask[dead].any()
        assert not v.action_pheromone[dead].any()
    assert resets >= k  # every copy went through at least one auto-reset


def test_vec_env_reset_seed_restarts_the_seed_stream():
    cfg = SMALL["highway"]
    a = pherl.VecEnv(cfg, 2, seed=5)
    b = pherl.VecEnv(cfg, 2, seed=0)
    a.reset()
    b.reset(seed=5)
    assert b.seed == 5
    for _ in range(30):
        acts = np.full((2, a.num_slots), a.neutral_action)
        a.step(acts)
        b.step(acts.reshape(-1))  # flat actions work too
    assert np.array_equal(a.obs, b.obs) and a.obs.shape == (2, a.num_slots, a.obs_dim)


@pytest.mark.parametrize("dtype", [np.int64, np.uint32, np.int8])
def test_actions_in_any_memory_order(dtype):
    """[K, S] actions are read by position whatever their memory layout: Fortran order,
    a transposed view and a strided view drive the same episode as a C-ordered copy."""
    cfg = SMALL["intersection"]
    envs = [pherl.VecEnv(cfg, 3, seed=2) for _ in range(4)]
    for v in envs:
        v.reset()
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.integers(0, envs[0].action_count, (3, envs[0].num_slots)).astype(dtype)
        wide = np.zeros((3, 2 * a.shape[1]), dtype)
        wide[:, ::2] = a
        layouts = [a, np.asfortranarray(a), np.ascontiguousarray(a.T).T, wide[:, ::2]]
        for v, x in zip(envs, layouts):
            assert np.array_equal(x, a)
            v.step(x)
        for v in envs[1:]:
            assert np.array_equal(v.obs, envs[0].obs)
            assert np.array_equal(v.reward, envs[0].reward)


def test_step_releases_the_gil():
    """A Python thread keeps running while another thread is inside VecEnv.step."""
    v = pherl.VecEnv(SCENARIOS["grid"], 4, threads=2)
    v.reset()
    acts = np.full((4, v.num_slots), v.neutral_action)
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(1)

    t = threading.Thread(target=ticker)
    t.start()
    try:
        for _ in range(100):
            v.step(acts)
    finally:
        stop.set()
        t.join()
    assert len(ticks) > 0


def test_spec():
    env = pherl.Env(SCENARIOS["highway"])
    spec = env.spec()
    assert spec["name"] == "highway" and spec["kind"] == "highway"
    assert spec["num_slots"] == 100 and spec["action_names"] == ["stay", "left", "right"]
    assert spec["obs_low"].dtype == np.float32 and len(spec["obs_names"]) == spec["obs_dim"]
    assert np.all(spec["obs_low"] <= 0) and np.all(spec["obs_high"] >= 0)
    assert spec["max_steps"] == 3600 and spec["num_zones"] == len(spec["zone_labels"]) == 12
    assert env.state().shape == (12,) and env.state().dtype == np.float32
    assert spec["state_dim"] == 12 and spec["state_names"][0].startswith("pheromone_")
    assert np.all(spec["state_low"] == -1) and np.all(spec["state_high"] == 1)
    v = pherl.VecEnv(SMALL["grid"], 3)
    v.reset()
    assert v.state().shape == (3, v.spec()["state_dim"])
    for kind in ("intersection", "grid"):
        s = pherl.Env(SCENARIOS[kind]).spec()
        assert s["kind"] == kind and s["action_names"] == ["yield", "go"]
        assert np.all(s["obs_low"] <= 0) and np.all(s["obs_high"] >= 0)  # empty rows fit


def test_configs_as_text_path_and_reproduce_plan(tmp_path):
    from pathlib import Path

    text = SCENARIOS["highway"].read_text()
    a, b, c = pherl.Env(text), pherl.Env(SCENARIOS["highway"]), pherl.Env(str(SCENARIOS["highway"]))
    assert a.config_yaml == b.config_yaml == c.config_yaml
    bare = pherl.Env(a.config_yaml)  # a bare scenario section
    assert bare.config_yaml == a.config_yaml
    q = Path(SCENARIOS["highway"]).parent / "reproduce-quick.yaml"
    e = pherl.Env(q, scenario="grid")
    assert e.name == "grid" and e.kind == "grid"
    v = pherl.VecEnv(q, 2, scenario="intersection", name="x")
    assert v.name == "x" and v.kind == "intersection"


def test_pickle_rebuilds_from_the_config():
    env = pherl.Env(SMALL["grid"], name="g")
    env.reset(3)
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.config_yaml == env.config_yaml and env2.name == "g"
    assert random_episode(env2, 4)[-1][0].tobytes() == random_episode(env, 4)[-1][0].tobytes()
    v = pherl.VecEnv(SMALL["grid"], 3, threads=2, seed=9)
    v2 = pickle.loads(pickle.dumps(v))
    assert (v2.copies, v2.threads, v2.seed, v2.config_yaml) == (3, 2, 9, v.config_yaml)


def test_trip_records_and_stats():
    env = pherl.Env(SMALL["highway"])
    random_episode(env, 2)
    t = env.trip_records()
    assert len(t["vehicle"]) == 30 and np.all(np.isfinite(t["arrival"]))
    assert np.all(t["arrival"] > t["depart"])
    st = env.stats()
    assert st["all_arrived"] and st["arrived"] == 30 and st["episode_seed"] == 2


def test_heuristic_actions_matches_masked_argmax():
    ph = np.array([[0.1, 0.5, 0.5], [0.9, 0.2, 0.3], [0.0, 0.0, 0.0]], np.float32)
    mask = np.array([[1, 1, 1], [0, 1, 1], [0, 0, 0]], np.int8)
    active = np.array([True, True, True])
    assert pherl.heuristic_actions(ph, mask, active, 0).tolist() == [1, 2, 0]
    assert pherl.heuristic_actions(ph, mask, ~active, 0).tolist() == [0, 0, 0]


def test_heuristic_actions_refuses_mismatched_arrays():
    v = pherl.VecEnv(SMALL["intersection"], 2)
    v.reset()
    ok = pherl.heuristic_actions(v.action_pheromone, v.action_mask, v.active, v.neutral_action)
    assert ok.shape == v.active.shape
    # One copy's pheromone against both copies' masks: refused, not broadcast.
    with pytest.raises(ValueError, match="the same shape"):
        pherl.heuristic_actions(v.action_pheromone[0], v.action_mask, v.active, 1)
    with pytest.raises(ValueError, match="active must have shape"):
        pherl.heuristic_actions(v.action_pheromone, v.action_mask, v.active[0], 1)
    with pytest.raises(TypeError, match="neutral_action must be an integer"):
        pherl.heuristic_actions(v.action_pheromone, v.action_mask, v.active, None)
    with pytest.raises(ValueError, match="neutral_action must be in"):
        pherl.heuristic_actions(v.action_pheromone, v.action_mask, v.active, 7)
    # Lists work like arrays.
    assert pherl.heuristic_actions([[0.1, 0.5]], [[1, 1]], [True], 0).tolist() == [1]


def test_vec_env_steps_in_a_forked_child():
    """multiprocessing forks by default on Linux: a VecEnv with helper threads, inherited
    by a child, steps there (on new helpers) exactly as in the parent and drops cleanly,
    instead of waiting forever on the parent's threads."""
    import hashlib
    import os
    import signal

    v = pherl.VecEnv(SMALL["intersection"], 4, threads=2)
    v.reset()
    assert v.threads == 2
    acts = np.zeros((4, v.num_slots), np.int64)

    def run():
        for _ in range(6):  # the inline and threaded probe steps, then the faster way
            v.step(acts)
        return hashlib.sha256(v.obs.tobytes() + v.reward.tobytes()).hexdigest().encode()

    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: its digest, a reset, then the env dropped; exit 0
        code = 1
        try:
            signal.alarm(30)  # a hang fails the test instead of stalling it
            os.write(w, run())
            v.reset(3)
            v.step(acts)
            v = None  # the parent's helpers are let go of, not joined
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    child = os.read(r, 200)
    os.close(r)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, status
    assert child == run()


def _vecenv_threads():
    """The thread ids of this process's VecEnv helper threads (Linux's /proc)."""
    import os

    tids = set()
    for t in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{t}/comm") as f:
                if f.read().startswith("pherl-vecenv"):
                    tids.add(t)
        except FileNotFoundError:  # a thread that ended meanwhile
            pass
    return tids


def test_close_ends_the_threads_and_later_calls_raise():
    import gc

    gc.collect()  # other tests' envs may end their threads any time; ids, not counts
    before = _vecenv_threads()
    with pherl.VecEnv(SMALL["intersection"], 4, threads=2) as v:
        v.reset()
        v.step(np.zeros((4, v.num_slots), np.int64))
        assert not v.closed
        mine = _vecenv_threads() - before
        assert len(mine) == 1, mine
    assert v.closed
    assert not (mine & _vecenv_threads()), "the helper thread outlived close()"
    for call in (lambda: v.reset(), lambda: v.step(np.zeros((4, v.num_slots), np.int64))):
        with pytest.raises(RuntimeError, match="the env is closed"):
            call()
    v.close()  # twice is fine
    e = pherl.Env(SMALL["highway"])
    e.close()
    with pytest.raises(RuntimeError, match="the env is closed"):
        e.reset(0)
    # The adapters close what they wrap.
    from pherl.gymnasium import SlotVectorEnv
    from pherl.pettingzoo import parallel_env

    p = parallel_env(SMALL["highway"])
    p.reset(seed=0)
    p.close()
    with pytest.raises(RuntimeError, match="the env is closed"):
        p.reset(seed=0)
    g = SlotVectorEnv(SMALL["intersection"], copies=2)
    g.reset(seed=0)
    g.close()
    with pytest.raises(RuntimeError, match="the env is closed"):
        g.reset(seed=0)
