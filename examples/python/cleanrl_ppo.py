#!/usr/bin/env python3
"""CleanRL-style single-file PPO over pherl's batch API, in NumPy only (no torch).

One policy shared by every vehicle (parameter sharing, thesis §5.2), trained on K copies
of the small blocked highway of `common.py` (the task, the held-out evaluation against
uniform-random-legal and always-stay, and the run record the examples share). Sampling
and the loss use the action mask, so the policy never picks an illegal action.

Slots are agents: a slot holds one vehicle from the step it enters until it arrives, so
each (copy, slot) row of the batch arrays is one agent's trajectory, and GAE runs along
it: the next state of an active row is the same row one step later, unless the agent
terminated (no bootstrap) or was truncated (bootstrap from its final observation, which
the row holds in that step). Inactive rows are masked out of the loss.

    python examples/python/cleanrl_ppo.py --total-steps 1000000 --seed 1

Seeded end to end (`--seed`: the network's initialisation, the action draws, the
minibatches and the VecEnv's episodes). Prints one line per iteration: agent-steps, mean
return per vehicle of the episodes that finished in the iteration, their mean travel
time, and the losses; then the greedy and the sampled policy beside the untrained
network's greedy policy, uniform random and always-stay, on the same held-out seeds;
`--json PATH` writes the run's record for `learning_table.py`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import pherl
from common import CONFIG, add_eval_args, evaluate_all, print_eval, sample_masked, write_record


# --- a tiny MLP with manual backprop and Adam --------------------------------------------
class MLP:
    def __init__(self, sizes, rng, out_scale=1.0):
        self.params = []
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
            scale = np.sqrt(2.0) if i < len(sizes) - 2 else out_scale
            w = rng.standard_normal((a, b)) * scale / np.sqrt(a)  # ~orthogonal-init scale
            self.params += [w.astype(np.float32), np.zeros(b, np.float32)]

    def forward(self, x):
        self.acts = [x]
        n = len(self.params) // 2
        for i in range(n):
            x = x @ self.params[2 * i] + self.params[2 * i + 1]
            if i < n - 1:
                x = np.tanh(x)
            self.acts.append(x)
        return x

    def backward(self, grad):
        grads = [None] * len(self.params)
        n = len(self.params) // 2
        for i in reversed(range(n)):
            a_in = self.acts[i]
            grads[2 * i] = a_in.T @ grad
            grads[2 * i + 1] = grad.sum(0)
            if i > 0:
                grad = (grad @ self.params[2 * i].T) * (1.0 - self.acts[i] ** 2)
        return grads


class Adam:
    def __init__(self, params, lr, eps=1e-5):
        self.params, self.lr, self.eps, self.t = params, lr, eps, 0
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]

    def step(self, grads, max_norm=0.5):
        norm = np.sqrt(sum(float((g**2).sum()) for g in grads))
        scale = min(1.0, max_norm / (norm + 1e-8))
        self.t += 1
        b1, b2 = 0.9, 0.999
        for p, g, m, v in zip(self.params, grads, self.m, self.v):
            g = g * scale
            m *= b1
            m += (1 - b1) * g
            v *= b2
            v += (1 - b2) * g * g
            mh = m / (1 - b1**self.t)
            vh = v / (1 - b2**self.t)
            p -= self.lr * mh / (np.sqrt(vh) + self.eps)


def masked_log_softmax(logits, mask):
    z = np.where(mask, logits, -1e9)
    z = z - z.max(-1, keepdims=True)
    return z - np.log(np.exp(z).sum(-1, keepdims=True))


def sample(logp, rng):
    u = rng.random(logp.shape[:-1] + (1,))
    return (np.exp(logp).cumsum(-1) < u).sum(-1).clip(0, logp.shape[-1] - 1)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--total-steps", type=int, default=1_000_000, help="agent-steps")
    p.add_argument("--copies", type=int, default=8)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--rollout", type=int, default=64, help="env steps per iteration")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--clip", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--minibatch", type=int, default=1024)
    p.add_argument("--seed", type=int, default=1)
    add_eval_args(p)
    args = p.parse_args()

    rng = np.random.default_rng(args.seed)
    v = pherl.VecEnv(CONFIG, args.copies, threads=args.threads, seed=args.seed)
    K, S, D, A = v.copies, v.num_slots, v.obs_dim, v.action_count
    actor = MLP([D, 64, 64, A], rng, out_scale=0.01)
    critic = MLP([D, 64, 64, 1], rng, out_scale=1.0)
    opt = Adam(actor.params + critic.params, args.lr)
    init_actor = MLP([D, 64, 64, A], rng)
    init_actor.params = [p.copy() for p in actor.params]  # the untrained policy, for comparison
    T = args.rollout

    obs_b = np.zeros((T, K, S, D), np.float32)
    mask_b = np.zeros((T, K, S, A), bool)
    act_b = np.zeros((T, K, S), np.int64)
    logp_b = np.zeros((T, K, S), np.float32)
    val_b = np.zeros((T + 1, K, S), np.float32)
    active_b = np.zeros((T + 1, K, S), bool)
    rew_b = np.zeros((T + 1, K, S), np.float32)
    term_b = np.zeros((T + 1, K, S), bool)
    trunc_b = np.zeros((T + 1, K, S), bool)

    v.reset()
    ep_ret = np.zeros((K, S))
    done_rets, done_travel = [], []
    curve = []
    steps, it, t0 = 0, 0, time.time()
    print("iter  agent-steps  episodes  return/vehicle  travel(s)   pg_loss  v_loss  entropy")
    while steps < args.total_steps:
        it += 1
        for t in range(T):
            o = v.obs.copy()
            m = v.action_mask.astype(bool)
            act = v.active.copy()
            obs_b[t], mask_b[t], active_b[t] = o, m, act
            val_b[t] = critic.forward(o.reshape(-1, D)).reshape(K, S)
            logp = masked_log_softmax(actor.forward(o.reshape(-1, D)), m.reshape(-1, A))
            a = sample(logp, rng)
            logp_b[t] = logp[np.arange(K * S), a].reshape(K, S)
            a = np.where(act.reshape(-1), a, v.neutral_action).reshape(K, S)
            act_b[t] = a
            steps += int(act.sum())
            v.step(a)
            rew_b[t + 1], term_b[t + 1], trunc_b[t + 1] = v.reward, v.terminated, v.truncated
            ep_ret += np.where(act, v.reward, 0.0)
            for k in np.flatnonzero(v.episode_done):
                done_rets.append(ep_ret[k].mean())
                tr = v.trip_records(k)
                done_travel.append(float(np.nanmean(tr["arrival"] - tr["depart"])))
                ep_ret[k] = 0.0
        active_b[T] = v.active
        val_b[T] = critic.forward(v.obs.reshape(-1, D)).reshape(K, S)

        # GAE along each slot's trajectory
        adv = np.zeros((T, K, S), np.float32)
        last = np.zeros((K, S), np.float32)
        for t in reversed(range(T)):
            cont = active_b[t + 1]
            next_v = np.where(cont | trunc_b[t + 1], val_b[t + 1], 0.0)
            delta = rew_b[t + 1] + args.gamma * next_v - val_b[t]
            last = delta + args.gamma * args.gae_lambda * np.where(cont, last, 0.0)
            adv[t] = last
        ret = adv + val_b[:T]
        sel = active_b[:T]
        X, M, Aa = obs_b[sel], mask_b[sel], act_b[sel]
        LP, ADV, RET = logp_b[sel], adv[sel], ret[sel]
        n = len(X)

        pg_l = v_l = ent_m = 0.0
        for _ in range(args.epochs):
            perm = rng.permutation(n)
            for s0 in range(0, n, args.minibatch):
                idx = perm[s0 : s0 + args.minibatch]
                x, m, a, lp0 = X[idx], M[idx], Aa[idx], LP[idx]
                ad = ADV[idx]
                ad = (ad - ad.mean()) / (ad.std() + 1e-8)
                N = len(idx)
                logp = masked_log_softmax(actor.forward(x), m)
                pr = np.exp(logp)
                lpa = logp[np.arange(N), a]
                ratio = np.exp(lpa - lp0)
                unclipped, clipped = ratio * ad, np.clip(ratio, 1 - args.clip, 1 + args.clip) * ad
                g = np.where(unclipped <= clipped, -ad * ratio, 0.0) / N
                plogp = np.where(m, pr * logp, 0.0)
                H = -plogp.sum(-1)
                dH = -np.where(m, pr * (logp + H[:, None]), 0.0)
                onehot = np.eye(A, dtype=np.float32)[a]
                dz = g[:, None] * (onehot - pr) - args.ent_coef * dH / N
                ga = actor.backward(dz.astype(np.float32))
                val = critic.forward(x)[:, 0]
                dv = ((val - RET[idx]) / N)[:, None].astype(np.float32)
                gc = critic.backward(dv)
                opt.step(ga + gc)
                pg_l = float(-np.minimum(unclipped, clipped).mean())
                v_l = float(0.5 * ((val - RET[idx]) ** 2).mean())
                ent_m = float(H.mean())
        r = np.mean(done_rets) if done_rets else float("nan")
        tt = np.mean(done_travel) if done_travel else float("nan")
        curve.append(r)
        print(f"{it:4d} {steps:12d} {len(done_rets):9d} {r:15.1f} {tt:10.2f} {pg_l:9.4f} {v_l:7.2f} {ent_m:8.3f}",
              flush=True)
        done_rets, done_travel = [], []

    train_s = time.time() - t0
    print(f"trained {steps} agent-steps in {train_s:.1f} s")

    def greedy_of(net):
        def greedy(env, _rng):
            lp = masked_log_softmax(net.forward(env.obs), env.action_mask.astype(bool))
            return lp.argmax(-1)

        return greedy

    def sampled_of(net):
        def sampled(env, rng):
            return sample_masked(net.forward(env.obs), env.action_mask.astype(bool), rng)

        return sampled

    seeds, results = evaluate_all({"trained_greedy": greedy_of(actor),
                                   "trained_sampled": sampled_of(actor),
                                   "untrained_greedy": greedy_of(init_actor)},
                                  args.eval_seeds, args.eval_base)
    print_eval(seeds, results)
    if args.json:
        write_record(args.json, "cleanrl_ppo", args, train_s, curve, seeds, results, steps)


if __name__ == "__main__":
    main()
