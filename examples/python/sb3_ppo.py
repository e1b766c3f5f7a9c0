#!/usr/bin/env python3
"""Stable-Baselines3 PPO on pherl's small highway, through pherl.sb3.SB3VecEnv.

One SB3 sub-env per slot (Gymnasium's SlotVectorEnv adapted to SB3's same-step
auto-reset), one MLP policy shared by every vehicle. Not part of the test run
(python/tests_real has SB3's smoke tests). SB3 needs torch (the CUDA build from PyPI,
several GB); after `scripts/test`, its cached venv of them runs this file:

    PYTHONPATH=target/scripts-test/real-site $(scripts/real-venv)/bin/python \
        examples/python/sb3_ppo.py --total-steps 300000

or, in a venv of its own: `pip install stable-baselines3 && pip install .`.

Prints, per rollout, the mean return per vehicle and the mean travel time of the
episodes that finished in it (the learning curve), then a greedy evaluation beside
uniform random and always-stay on the same held-out seeds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

import pherl
from pherl.sb3 import SB3VecEnv

CONFIG = """
kind: highway
lanes: 2
max_agents: 20
mask_unsafe_lane_changes: true
demand: {vehicles: 20}
blockage: {start_time_max: 10}
"""


class Curve(BaseCallback):
    """Per-vehicle returns and travel times of the episodes that finish, per rollout."""

    def __init__(self, env: SB3VecEnv):
        super().__init__()
        self.env = env
        self.ret = np.zeros(env.num_envs)
        self.done_rets, self.travel = [], []
        self.t0 = time.time()

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        rewards = self.locals["rewards"]
        acted = np.array([i["active"] or "terminal_observation" in i for i in infos])
        self.ret += np.where(acted, rewards, 0.0)
        v = self.env.venv.pherl_vec_env
        s = v.num_slots
        for k in np.flatnonzero(v.episode_done):
            self.done_rets.append(self.ret[k * s:(k + 1) * s].mean())
            t = v.trip_records(int(k))
            self.travel.append(float(np.nanmean(t["arrival"] - t["depart"])))
            self.ret[k * s:(k + 1) * s] = 0.0
        return True

    def _on_rollout_end(self) -> None:
        if self.done_rets:
            print(f"{self.num_timesteps:10d} sub-env steps  {len(self.done_rets):3d} episodes  "
                  f"return/vehicle {np.mean(self.done_rets):8.1f}  travel {np.mean(self.travel):7.2f} s"
                  f"  ({time.time() - self.t0:.0f} s)", flush=True)
        self.done_rets, self.travel = [], []


def evaluate(policy, seeds):
    env = pherl.Env(CONFIG)
    rets, travel = [], []
    rng = np.random.default_rng(2)
    for seed in seeds:
        env.reset(seed)
        ret = np.zeros(env.num_slots)
        while not env.episode_done:
            a = policy(env, rng)
            env.step(np.where(env.active, a, env.neutral_action))
            ret += env.reward
        t = env.trip_records()
        rets.append(ret.mean())
        travel.append(np.nanmean(t["arrival"] - t["depart"]))
    return float(np.mean(rets)), float(np.mean(travel))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--total-steps", type=int, default=300_000, help="SB3 timesteps (sub-env steps)")
    p.add_argument("--copies", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()

    env = SB3VecEnv(CONFIG, copies=args.copies, threads=2, seed=args.seed)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=1024, n_epochs=4, learning_rate=1e-3,
                gamma=0.99, ent_coef=0.01, seed=args.seed, device="cpu", verbose=0)
    model.learn(args.total_steps, callback=Curve(env))

    seeds = [10_000 + i for i in range(8)]

    def greedy(e, _rng):
        a, _ = model.predict(e.obs, deterministic=True)
        return a

    def random_legal(e, rng):
        m = e.action_mask.astype(bool)
        return np.where(m, rng.random(m.shape), -1.0).argmax(-1)

    def stay(e, _rng):
        return np.zeros(e.num_slots, np.int64)

    print("evaluation over 8 held-out seeds (return/vehicle, travel time s):")
    for name, pol in [("greedy SB3 PPO", greedy), ("uniform random legal", random_legal),
                      ("always stay", stay)]:
        r, t = evaluate(pol, seeds)
        print(f"  {name:22s} {r:9.1f} {t:9.2f}")


if __name__ == "__main__":
    main()
