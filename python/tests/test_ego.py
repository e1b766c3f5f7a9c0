"""The single-agent Gymnasium form (`pherl.ego.EgoEnv`) and its registered ids: the
real `gymnasium.utils.env_checker.check_env` on every id, reset until the ego enters,
an ego that never enters, termination on arrival, truncation at the step limit,
seeding, the other vehicles on built-in models, frames, bad input."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from pherl.ego import IDS, EgoEnv, EgoNeverEntered

KINDS = {"pherl/Highway-v0": "highway", "pherl/Intersection-v0": "intersection",
         "pherl/Grid-v0": "grid", "pherl/Merge-v0": "merge"}


def test_every_scenario_kind_has_an_id():
    """Every `kind:` the env crate registers (its error for an unknown kind lists them)
    has an id, so that a new kind fails here until it gets one. (`signals` is not a
    `kind:` of the env crate: traffic lights under SUMO, no ego form.)"""
    import re

    import pherl

    with pytest.raises(pherl.ConfigError) as e:
        pherl.Env("kind: nope\n")
    listed = re.search(r"expected one of (.*)", str(e.value)).group(1).split("\n")[0]
    assert sorted(re.findall(r"`(\w+)`", listed)) == sorted(KINDS.values())
    assert IDS == KINDS
    for env_id in KINDS:
        assert env_id in gymnasium.envs.registration.registry, env_id


@pytest.mark.parametrize("env_id", sorted(KINDS))
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes_for_every_id(env_id, render_mode):
    env = gymnasium.make(env_id, render_mode=render_mode)
    assert env.unwrapped.pherl_env.kind == KINDS[env_id]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()


def run_episode(env, seed, policy):
    obs, info = env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, info))
        assert obs in env.observation_space
        ret += r
        steps += 1
        if term or trunc:
            return ret, steps, term, trunc


def neutral(env):
    n = env.spec_dict["neutral_action"]  # stay / go: always legal
    return lambda obs, info: n


@pytest.mark.parametrize("name", ["highway", "intersection", "grid", "merge"])
def test_the_ego_arrives_and_is_terminated(name):
    env = EgoEnv(name)
    ret, steps, term, trunc = run_episode(env, 0, neutral(env))
    assert term and not trunc
    trips = env.pherl_env.trip_records()
    assert np.isfinite(trips["arrival"][0]), "terminated, but slot 0's vehicle has no arrival"
    with pytest.raises(RuntimeError, match="step after the ego's episode ended"):
        env.step(0)
    # The same seed, the same episode; the Rust episode is the multi-agent env's seed.
    assert run_episode(env, 0, neutral(env)) == (ret, steps, term, trunc)


def test_truncated_at_the_step_limit_and_reset_waits_for_the_ego():
    # One lane, 2 s headway: vehicle 5 departs at 10 s; the road is 1000 m at 20 m/s.
    cfg = "kind: highway\nlanes: 1\nmax_agents: 6\nmax_steps: 30\ndemand: {vehicles: 6}\nblockage: {count: 0}\n"
    env = EgoEnv(cfg, ego=5)
    obs, info = env.reset(seed=1)
    before = info["steps_before_entry"]
    assert 9 <= before <= 12, before
    assert env.pherl_env.active[5]
    assert np.isfinite(env.pherl_env.trip_records()["depart"][:5]).all()
    assert obs.tolist() == env.pherl_env.obs[5].tolist()
    steps, trunc = 0, False
    while not trunc:
        obs, r, term, trunc, info = env.step(0)
        assert not term
        steps += 1
    # 1000 m at 20 m/s takes 50 s: the step limit (30 steps of 1 s) cuts the ego off.
    assert before + steps == 30


def test_an_ego_that_never_enters_is_reported():
    cfg = "kind: highway\nlanes: 1\nmax_agents: 6\nmax_steps: 4\ndemand: {vehicles: 6}\nblockage: {count: 0}\n"
    env = EgoEnv(cfg, ego=5)
    with pytest.raises(EgoNeverEntered, match=r"slot 5\) never entered .* seed 3: it ended after 4 steps"):
        env.reset(seed=3)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(0)


def test_reset_without_seed_draws_from_np_random():
    env = EgoEnv("highway")
    env.reset(seed=7)
    a = env.reset()[1]["episode_seed"]
    env.reset(seed=7)
    b = env.reset()[1]["episode_seed"]
    assert a == b
    assert env.reset(seed=7)[1]["episode_seed"] == 7
    c = env.reset()[1]["episode_seed"]
    assert env.reset()[1]["episode_seed"] != c


def test_the_other_vehicles_ignore_everything_but_the_ego():
    """Driving the ego two ways changes only what the ego's actions can change; the
    built-in drivers change lanes by themselves (under `control: agents` with every slot
    staying, nobody would)."""
    cfg = "kind: highway\nlanes: 2\nmax_agents: 21\ndemand: {vehicles: 21}\nblockage: {start_time_max: 10}\n"
    env = EgoEnv(cfg, ego=20)
    run_episode(env, 0, lambda o, i: 0)
    trips = env.pherl_env.trip_records()
    assert trips["lane_changes"][20] == 0
    assert trips["lane_changes"][:20].sum() > 0
    assert env.pherl_env.ego == 20


def test_bad_input():
    with pytest.raises(ValueError, match=r"ego: must be a slot of the demand, 0\.\.100, got 100"):
        EgoEnv("highway", ego=100)
    with pytest.raises(TypeError, match="ego must be an integer, not bool"):
        EgoEnv("highway", ego=True)
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        EgoEnv("highway", render_mode="human")
    with pytest.raises(ValueError, match="width must be in 1..=4096"):
        EgoEnv("highway", render_mode="rgb_array", render_width=0)
    env = EgoEnv("highway")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be in 0\.\.2, got 3"):
        env.step(3)
    with pytest.raises(TypeError, match="action must be an integer, got float"):
        env.step(1.5)
    with pytest.raises(TypeError, match="not bool"):
        env.step(True)
    env.step(np.int64(0))
    env.step(np.array(0))


def test_make_by_module_id_without_import():
    import subprocess
    import sys

    code = (
        "import sys, gymnasium\n"
        "assert 'pherl' not in sys.modules\n"
        "env = gymnasium.make('pherl.ego:pherl/Grid-v0')\n"
        "print(env.unwrapped.pherl_env.kind)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout == "grid\n", r.stderr


EGO = (255, 170, 0)


def colour(frame, at):
    return tuple(int(c) for c in frame[at[0], at[1]])


@pytest.mark.parametrize("name", ["highway", "intersection", "grid", "merge"])
def test_ego_frames_show_the_ego_where_it_is(name):
    env = EgoEnv(name, render_mode="rgb_array", render_width=400, render_height=300)
    env.reset(seed=0)
    e = env.pherl_env
    frames = []
    for _ in range(3):
        f = env.render()
        assert f.shape == (300, 400, 3) and f.dtype == np.uint8
        at = e.render_pixel_of(0, 400, 300)
        assert at is not None
        assert colour(f, at) == EGO
        # The ego is drawn around its position and nowhere else.
        ys, xs = np.nonzero((f == EGO).all(axis=-1))
        assert 0 < len(ys) and np.hypot(ys - at[0], xs - at[1]).max() < 20
        frames.append(f)
        env.step(first_legal(e))
    assert not np.array_equal(frames[0], frames[2]), "the frame did not change as the ego drove"


def first_legal(e):
    return int(np.flatnonzero(e.action_mask[0])[0])


def test_the_ego_survives_pickling():
    import pickle

    import pherl

    e = pickle.loads(pickle.dumps(pherl.Env("highway", ego=3)))
    assert e.ego == 3 and pherl.Env("highway").ego is None
    env = pickle.loads(pickle.dumps(EgoEnv("grid", ego=2)))
    assert env.ego == 2 and env.reset(seed=0)[0] in env.observation_space
