"""Determinism across the language boundary: the same config and seed give bit-identical
episodes through Python (the batch API and the PettingZoo dict API) and through
`pherl eval` (the Rust evaluation protocol).

`pherl eval --json` reports metrics of whole episodes; the ones derived from the trip
records (travel, waiting, stops, lane changes, counts, simulation time) are recomputed
here from `Env.trip_records()` in the same order and arithmetic, so they agree to the
last bit only if every vehicle of the episode moved identically.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import pherl
from pherl_cases import SMALL

# pherl_experiments::runner::run_seed: the episode seed of evaluation run (seed, trial).
RUN_SEED_XOR = 0x5045_524C_4556_414C


def run_seed(seed: int, trial: int) -> int:
    return pherl.episode_seed(seed ^ RUN_SEED_XOR, trial, 0)


TRIAL = {"highway": (30, 15.0), "intersection": (12, 15.0), "grid": (8, 15.0)}


def run_config(kind: str, seed: int, control: str = "agents") -> str:
    vehicles, speed = TRIAL[kind]
    text = SMALL[kind].replace("  kind: " + kind + "\n", f"  kind: {kind}\n  control: {control}\n")
    return text + f"eval:\n  seeds: [{seed}]\n  trials: [{{vehicles: {vehicles}, depart_speed: {speed}}}]\n"


def mean(xs):
    s = 0.0
    for x in xs:
        s += x
    return s / len(xs) if xs else None


def trip_metrics(env: pherl.Env) -> dict:
    """What pherl_experiments::metrics::run_metrics derives from the trip records
    (the ones `pherl eval --json` reports)."""
    t = env.trip_records()
    inserted = ~np.isnan(t["depart"])
    arrived = ~np.isnan(t["arrival"])
    travel = [float(a - d) for a, d, ok in zip(t["arrival"], t["depart"], arrived & inserted) if ok]
    ins = np.flatnonzero(inserted)
    return {
        "simulation_time": float(env.step_count) * env.spec()["step_length"],
        "mean_travel_time": mean(travel),
        "mean_waiting_time": mean([float(t["waiting_time"][i]) for i in ins]),
        "mean_stops": mean([float(t["stops"][i]) for i in ins]),
        "mean_lane_changes": mean([float(t["lane_changes"][i]) for i in ins]),
    }


def python_episode(config: str, seed: int, policy: str) -> pherl.Env:
    env = pherl.Env(config)
    spec = env.spec()
    env.reset(seed)
    neutral = np.full(env.num_slots, spec["neutral_action"])
    while not env.episode_done and env.step_count < spec["max_steps"]:
        if policy == "heuristic":
            a = pherl.heuristic_actions(env.action_pheromone, env.action_mask, env.active,
                                        spec["neutral_action"])
        else:
            a = neutral
        env.step(a)
    return env


def pherl_eval(pherl_bin, path, policy):
    r = subprocess.run(
        [pherl_bin, "eval", str(path), "--policy", policy, "--json"],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("policy", ["heuristic", "builtin"])
@pytest.mark.parametrize("kind", list(SMALL))
def test_python_matches_pherl_eval(pherl_bin, tmp_path, kind, policy):
    seed = 3
    control = "builtin" if policy == "builtin" else "agents"
    cfg = run_config(kind, seed, control)
    path = tmp_path / f"{kind}.yaml"
    path.write_text(cfg)
    summary = pherl_eval(pherl_bin, path, policy)  # {metric: {mean, std, n, seed_std}}
    env = python_episode(cfg, run_seed(seed, 0), policy)
    assert env.stats()["all_arrived"]
    mine = trip_metrics(env)
    for name, value in mine.items():
        got = summary[name]
        assert got["n"] == 1
        assert got["mean"] == value, (name, got["mean"], value)  # bit-identical


@pytest.mark.parametrize("kind", list(SMALL))
def test_dict_api_runs_the_same_episode(kind):
    """The heuristic through PettingZoo's dicts drives the same episode as through the
    batch arrays (the empty steps the dict API runs inside reset/step included)."""
    from pherl.pettingzoo import parallel_env

    seed = run_seed(1, 0)
    ref = python_episode(SMALL[kind], seed, "heuristic")
    env = parallel_env(SMALL[kind])
    obs, infos = env.reset(seed=seed)
    while env.agents:
        acts = {}
        for a in env.agents:
            m, ph = infos[a]["action_mask"], infos[a]["action_pheromone"]
            acts[a] = int(pherl.heuristic_actions(ph[None], m[None], np.array([True]),
                                                  env.pherl_env.neutral_action)[0])
        obs, rew, term, trunc, infos = env.step(acts)
    inner = env.pherl_env
    assert inner.step_count == ref.step_count
    a, b = inner.trip_records(), ref.trip_records()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert np.array_equal(inner.state(), ref.state())


def test_vec_env_threads_do_not_change_episodes():
    cfg = SMALL["grid"]
    outs = []
    for threads in (1, 2):
        v = pherl.VecEnv(cfg, 4, threads=threads, seed=21)
        v.reset()
        h = []
        for _ in range(150):
            a = pherl.heuristic_actions(v.action_pheromone, v.action_mask, v.active,
                                        v.neutral_action)
            v.step(a)
            h.append(v.obs.tobytes() + v.reward.tobytes())
        outs.append(h)
    assert outs[0] == outs[1]
