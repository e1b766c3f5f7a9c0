#!/usr/bin/env python3
"""Stable-Baselines3 PPO on pherl's small blocked highway, through pherl.sb3.SB3VecEnv.

One SB3 sub-env per slot (Gymnasium's SlotVectorEnv adapted to SB3's same-step
auto-reset), one MLP policy shared by every vehicle. The task, the held-out evaluation
and the run record are `common.py`'s (the `aligned` profile's highway reward). Plain PPO
cannot mask its choices: an illegal one is executed as `stay` and penalised (-0.1), and
the observation (pheromones and lane) does not say which changes the simulator would
refuse, so by default (`--mask-in-obs 1`) the mask is appended to the observation (as
RLlib's `mask_in_obs=True`), which lets the policy learn when a change is legal;
`--mask-in-obs 0` trains on the bare observation. `maskable_ppo.py` is the masked form. Not part of the test run (python/tests_real has
SB3's smoke tests). SB3 needs torch; after `scripts/test`, its cached venv runs this
file:

    PYTHONPATH=target/scripts-test/real-site $(scripts/real-venv)/bin/python \\
        examples/python/sb3_ppo.py --total-steps 1000000 --seed 1

or, in a venv of its own: `pip install stable-baselines3 && pip install .`.

Seeded end to end: `--seed` seeds torch, NumPy and the VecEnv's episodes (SB3's
`seed=`); torch runs on one thread. Prints, per rollout, the mean return per vehicle and
travel time of the episodes that finished in it (the learning curve), then the greedy
and the sampled policy beside uniform random and always-stay on the same held-out seeds;
`--json PATH` writes the run's record for `learning_table.py`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from common import CONFIG, add_eval_args, evaluate_all, print_eval, sample_masked, write_record


def curve_callback(env):
    """Per-vehicle returns and travel times of the episodes that finish, per rollout."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Curve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.ret = np.zeros(env.num_envs)
            self.done_rets, self.travel, self.curve = [], [], []
            self.t0 = time.time()

        def _on_step(self) -> bool:
            infos = self.locals["infos"]
            rewards = self.locals["rewards"]
            acted = np.array([i["active"] or "terminal_observation" in i for i in infos])
            self.ret += np.where(acted, rewards, 0.0)
            v = env.venv.pherl_vec_env
            s = v.num_slots
            for k in np.flatnonzero(v.episode_done):
                self.done_rets.append(self.ret[k * s:(k + 1) * s].mean())
                t = v.trip_records(int(k))
                self.travel.append(float(np.nanmean(t["arrival"] - t["depart"])))
                self.ret[k * s:(k + 1) * s] = 0.0
            return True

        def _on_rollout_end(self) -> None:
            if self.done_rets:
                r = float(np.mean(self.done_rets))
                self.curve.append(r)
                print(f"{self.num_timesteps:10d} sub-env steps  {len(self.done_rets):3d} episodes  "
                      f"return/vehicle {r:8.2f}  travel {np.mean(self.travel):7.2f} s"
                      f"  ({time.time() - self.t0:.0f} s)", flush=True)
            self.done_rets, self.travel = [], []

    return Curve()


def mask_in_obs_env(env):
    """``env`` (an SB3VecEnv) with each sub-env's action mask appended to its observation
    (empty slots: all ones, as ``action_masks()`` gives them)."""
    import gymnasium
    from stable_baselines3.common.vec_env import VecEnvWrapper

    a = env.action_space.n
    low = np.concatenate([env.observation_space.low, np.zeros(a, np.float32)])
    high = np.concatenate([env.observation_space.high, np.ones(a, np.float32)])

    class MaskInObs(VecEnvWrapper):
        def __init__(self):
            super().__init__(env, observation_space=gymnasium.spaces.Box(low, high, dtype=np.float32))

        def reset(self):
            obs = self.venv.reset()
            return np.concatenate([obs, self.venv.action_masks()], 1, dtype=np.float32)

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            for i in np.flatnonzero(done):
                t = infos[i]["terminal_observation"]
                infos[i]["terminal_observation"] = np.concatenate([t, np.ones(a, np.float32)])
            obs = np.concatenate([obs, self.venv.action_masks()], 1, dtype=np.float32)
            return obs, rew, done, infos

        def action_masks(self):
            return self.venv.action_masks()

    return MaskInObs()


def parser(doc, default_steps):
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--total-steps", type=int, default=default_steps,
                   help="SB3 timesteps (sub-env steps: copies x slots per env step)")
    p.add_argument("--copies", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--ent-coef", type=float, default=0.01)
    add_eval_args(p)
    return p


def train_and_evaluate(args, algo, name, masked, mask_in_obs=False):
    """Trains ``algo`` (SB3's PPO or sb3-contrib's MaskablePPO) and evaluates it."""
    from pherl.sb3 import SB3VecEnv

    torch.set_num_threads(1)
    base = SB3VecEnv(CONFIG, copies=args.copies, threads=1, seed=args.seed)
    env = mask_in_obs_env(base) if mask_in_obs else base
    model = algo("MlpPolicy", env, n_steps=64, batch_size=1024, n_epochs=4,
                 learning_rate=args.lr, gamma=0.99, gae_lambda=0.95, ent_coef=args.ent_coef,
                 seed=args.seed, device="cpu", verbose=0)
    cb = curve_callback(base)
    t0 = time.time()
    model.learn(args.total_steps, callback=cb)
    train_s = time.time() - t0
    print(f"trained {model.num_timesteps} sub-env steps in {train_s:.1f} s")
    policy = model.policy

    def logits(e):
        with torch.no_grad():
            obs = np.array(e.obs, np.float32)
            if mask_in_obs:
                m = e.action_mask.astype(np.float32)
                m[~e.active] = 1.0
                obs = np.concatenate([obs, m], 1)
            obs = torch.as_tensor(obs)
            return policy.get_distribution(obs).distribution.logits.numpy()

    def greedy(e, _rng):
        z = logits(e)
        if masked:
            z = np.where(e.action_mask.astype(bool), z, -np.inf)
        return z.argmax(-1)

    def sampled(e, rng):
        z = logits(e)
        m = e.action_mask.astype(bool) if masked else np.ones(z.shape, bool)
        return sample_masked(z, m, rng)

    seeds, results = evaluate_all({"trained_greedy": greedy, "trained_sampled": sampled},
                                  args.eval_seeds, args.eval_base)
    print_eval(seeds, results)
    if args.json:
        write_record(args.json, name, args, train_s, cb.curve, seeds, results, model.num_timesteps)
    env.close()


def main():
    from stable_baselines3 import PPO

    p = parser(__doc__, 1_000_000)
    p.add_argument("--mask-in-obs", type=int, choices=(0, 1), default=1,
                   help="append the action mask to the observation (default 1)")
    args = p.parse_args()
    train_and_evaluate(args, PPO, "sb3_ppo" if args.mask_in_obs else "sb3_ppo_bare_obs",
                       masked=False, mask_in_obs=bool(args.mask_in_obs))


if __name__ == "__main__":
    main()
