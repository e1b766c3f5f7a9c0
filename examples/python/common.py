"""What the learning examples share: the task (the small blocked highway), the held-out
evaluation against uniform-random-legal and always-stay on the same seeds, and the
per-run record (`--json`) that `examples/python/learning_table.py` collects.

The task is the highway of `crates/experiments/tests/it/scenario_learning.rs`: 2 lanes,
20 vehicles, one blockage from 10 s at most, with the `aligned` reward profile's highway
weights (eq. 6.6's -1 per step plus 0.5 `exp(-beta MAD)`, -0.1 per illegal action; see
`pherl_env::RewardProfile`). A vehicle that stays in the blocked lane waits for the
blockage to end, so always-stay is far worse than moving; uniform random over legal
actions changes lanes often enough to pass it, so it is a strong baseline (within about
0.5 s of the best travel time). As printed (MAD weight 1) the bonus nearly cancels the
step penalty and pays a spread of vehicles over both lanes, which uniform random gives
best: a travel-time-optimal policy scores below random there. Evaluation reports that
return too (`return_as_printed`), from a second env stepped in lockstep with the same
actions (the reward does not change the dynamics).

Seeds: training episodes run on `pherl.episode_seed(seed, copy, episode)` (64-bit
hashes); evaluation runs one episode per held-out seed `10_000 + i`, never trained on
and never tuned on (the examples' settings were chosen on seeds `20_000 + i`). Every
policy is evaluated on the same seeds, its random draws from `np.random.default_rng(
EVAL_RNG_SEED)`.
"""

from __future__ import annotations

import json
import os
import platform
import time

import numpy as np

import pherl

CONFIG = """
kind: highway
lanes: 2
max_agents: 20
mask_unsafe_lane_changes: true
demand: {vehicles: 20}
blockage: {start_time_max: 10}
reward: {mad_weight: 0.5}
"""

# The same scenario with eq. 6.6 as printed (MAD weight 1): evaluation only.
CONFIG_AS_PRINTED = CONFIG.replace("reward: {mad_weight: 0.5}", "reward: {mad_weight: 1}")

HELD_OUT_BASE = 10_000
TUNING_BASE = 20_000
EVAL_RNG_SEED = 2


def held_out_seeds(n, base=HELD_OUT_BASE):
    return [base + i for i in range(n)]


def evaluate(policy, seeds, rng_seed=EVAL_RNG_SEED):
    """One episode per seed. ``policy(env, rng) -> [S]`` actions (inactive slots are set to
    the neutral action here). Returns per-seed mean return per vehicle (eq. 6.6 summed
    over its trip) and mean travel time (s)."""
    env, twin = pherl.Env(CONFIG), pherl.Env(CONFIG_AS_PRINTED)
    rng = np.random.default_rng(rng_seed)
    rets, printed, travel = [], [], []
    for seed in seeds:
        env.reset(seed)
        twin.reset(seed)
        ret = np.zeros(env.num_slots)
        ret_p = np.zeros(env.num_slots)
        while not env.episode_done:
            a = np.asarray(policy(env, rng)).reshape(env.num_slots)
            a = np.where(env.active, a, env.neutral_action)
            env.step(a)
            twin.step(a)
            ret += env.reward
            ret_p += twin.reward
        if not (twin.episode_done and np.array_equal(env.obs, twin.obs)):
            raise RuntimeError("the as-printed twin diverged from the trained-on env")
        t = env.trip_records()
        rets.append(float(ret.mean()))
        printed.append(float(ret_p.mean()))
        travel.append(float(np.nanmean(t["arrival"] - t["depart"])))
    env.close()
    twin.close()
    return {"return": rets, "return_as_printed": printed, "travel": travel}


def random_legal(env, rng):
    m = env.action_mask.astype(bool)
    return np.where(m, rng.random(m.shape), -1.0).argmax(-1)


def always_stay(env, _rng):
    return np.full(env.num_slots, env.neutral_action, np.int64)


def sample_masked(logits, mask, rng):
    """One action per row from ``softmax(logits)`` restricted to ``mask``."""
    mask = mask | ~mask.any(-1, keepdims=True)  # an empty slot's all-zero mask: any action
    z = np.where(mask, logits, -np.inf)
    z = z - z.max(-1, keepdims=True)
    p = np.exp(z)
    p /= p.sum(-1, keepdims=True)
    u = rng.random((len(p), 1))
    return (p.cumsum(-1) < u).sum(-1).clip(0, p.shape[-1] - 1)


def summary(per_seed):
    return {f"{k}_mean": float(np.mean(per_seed[k]))
            for k in ("return", "return_as_printed", "travel")}


def evaluate_all(policies, n_seeds, base=HELD_OUT_BASE):
    """``policies``: name -> policy; the baselines are added. Returns name -> per-seed
    numbers and their means, all on the same held-out seeds (``base + i``)."""
    seeds = held_out_seeds(n_seeds, base)
    out = {}
    for name, pol in list(policies.items()) + [("random_legal", random_legal),
                                                ("always_stay", always_stay)]:
        per = evaluate(pol, seeds)
        out[name] = {**summary(per), **per}
    return seeds, out


def print_eval(seeds, results):
    print(f"evaluation over {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}): "
          "mean return/vehicle (trained-on reward; as printed), mean travel time (s)")
    for name, r in results.items():
        print(f"  {name:22s} {r['return_mean']:9.2f} {r['return_as_printed_mean']:9.2f} "
              f"{r['travel_mean']:9.2f}")


def versions():
    """Versions of what a run used (the libraries that are importable)."""
    v = {"python": platform.python_version(), "numpy": np.__version__,
         "pherl": getattr(pherl, "__version__", "unknown")}
    for mod in ("torch", "stable_baselines3", "sb3_contrib"):
        try:
            v[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return v


def add_eval_args(p):
    p.add_argument("--eval-seeds", type=int, default=16, help="evaluation episodes")
    p.add_argument("--eval-base", type=int, default=HELD_OUT_BASE,
                   help=f"first evaluation seed (held-out: {HELD_OUT_BASE}; tuning: {TUNING_BASE})")
    p.add_argument("--json", help="write the run's record (learning_table.py reads it)")


def write_record(path, example, args, train_s, curve, seeds, results, steps):
    """The per-run record the table script reads."""
    rec = {
        "example": example,
        "seed": args.seed,
        "total_steps": args.total_steps,
        "steps_done": int(steps),
        "train_wall_s": round(train_s, 1),
        "threads": int(os.environ.get("OMP_NUM_THREADS", "0") or 0),
        "curve": [float(x) for x in curve],
        "eval_seeds": seeds,
        "eval": results,
        "versions": versions(),
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    with open(path, "w") as f:
        json.dump(rec, f, indent=1)
