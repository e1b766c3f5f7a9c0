#!/usr/bin/env python3
"""Agent-steps per second from Python beside `pherl bench env` on the same cases.

The cases are `pherl bench env`'s (pherl_env::bench): the default highway (3 lanes,
1000 m, 100 vehicles, one blockage) as one env stepped directly, and 8 copies on 2
threads; `--all` adds the intersection and the 2x2 grid. The policy is the same: a
uniformly random action (legal or not) for every active slot; an agent-step is one
action of one active agent, and the time includes the resets.

Measured from Python:
- the batch API (`pherl.Env`, `pherl.VecEnv`): actions from a precomputed table of
  random integers, so that the policy costs next to nothing, as in Rust;
- the PettingZoo dict API (`pherl.pettingzoo.parallel_env`), one env, same policy, the
  dicts built and read every step (its rate is what a PettingZoo user's loop gets at
  best).

    python examples/python/bench.py [--seconds 3] [--all] [--pherl target/release/pherl]

Rates are wall-clock and, robust to other load on a shared machine, agent-steps per
CPU-second of the process, each with its ratio to Rust. Rounds alternate Rust and
Python; every case keeps its best round.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

# NumPy's OpenBLAS starts a pool of threads at import; the benchmark does no linear
# algebra, but their idle spinning counts against the process's CPU time, the second
# rate below. One BLAS thread keeps the CPU-time rate pherl's (set before the import;
# a value already in the environment wins).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import pherl

ROOT = Path(__file__).resolve().parents[2]
CASES = {
    "highway-3l-1000m-100a": "kind: highway\n",
    "intersection-100a": "kind: intersection\n",
    "grid-2x2-100a": "kind: grid\n",
}


def cpu():
    return time.process_time()


def bench_single(config, seconds, rng):
    env = pherl.Env(config)
    table = rng.integers(0, env.action_count, (4096, env.num_slots)).astype(np.uint32)

    def episode(seed, t):
        env.reset(seed)
        while not env.episode_done:
            env.step(table[t & 4095])
            t += 1
        # the env's own count of actions taken by active agents (what Rust counts)
        return env.stats()["agent_steps"], t

    episode(0, 0)  # warm-up
    n, t, seed = 0, 0, 1
    c0, w0 = cpu(), time.perf_counter()
    while True:
        k, t = episode(seed, t)
        n += k
        seed += 1
        if time.perf_counter() - w0 >= seconds:
            break
    return n, time.perf_counter() - w0, cpu() - c0


def bench_vec(config, seconds, rng, copies=8, threads=2):
    v = pherl.VecEnv(config, copies, threads=threads, seed=1)
    table = rng.integers(0, v.action_count, (1024, copies, v.num_slots)).astype(np.uint32)
    active = v.active
    v.reset()
    for t in range(200):
        v.step(table[t & 1023])
    n, t = 0, 0
    c0, w0 = cpu(), time.perf_counter()
    while True:
        for _ in range(50):
            # as Rust counts: the active agents of copies that will step (a copy whose
            # episode is done, and which the step resets, has none)
            n += int(np.count_nonzero(active))
            v.step(table[t & 1023])
            t += 1
        if time.perf_counter() - w0 >= seconds:
            break
    return n, time.perf_counter() - w0, cpu() - c0


def bench_pettingzoo(config, seconds, rng):
    from pherl.pettingzoo import parallel_env

    env = parallel_env(config)
    table = rng.integers(0, env.pherl_env.action_count, (4096, env.pherl_env.num_slots))
    index = {a: s for s, a in enumerate(env.possible_agents)}

    def episode(seed, t):
        env.reset(seed=seed)
        n = 0
        while env.agents:
            row = table[t & 4095]
            actions = {a: int(row[index[a]]) for a in env.agents}
            n += len(actions)
            env.step(actions)
            t += 1
        return n, t

    episode(0, 0)
    n, t, seed = 0, 0, 1
    c0, w0 = cpu(), time.perf_counter()
    while True:
        k, t = episode(seed, t)
        n += k
        seed += 1
        if time.perf_counter() - w0 >= seconds:
            break
    return n, time.perf_counter() - w0, cpu() - c0


def pherl_bench(binary, seconds):
    r = subprocess.run(
        [binary, "bench", "env", "--json", "--seconds", str(seconds)],
        capture_output=True, text=True, check=True,
    )
    return {d["case"]: d for d in map(json.loads, r.stdout.strip().splitlines())}


def find_pherl(arg):
    """--pherl, else this checkout's target/release/pherl, built first (cargo build
    --release -p pherl): the comparison always has its Rust side."""
    if arg:
        return arg
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "pherl"], cwd=ROOT, check=True)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "release" / "pherl")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="minimum seconds per case")
    ap.add_argument("--rounds", type=int, default=3, help="rounds; each case keeps its best")
    ap.add_argument("--all", action="store_true", help="also the intersection and the grid")
    ap.add_argument("--pherl", help="the pherl binary (default: target/release/pherl)")
    ap.add_argument("--no-rust", action="store_true", help="skip `pherl bench env`")
    ap.add_argument("--json", action="store_true", help="one JSON object per case")
    args = ap.parse_args()

    binary = None if args.no_rust else find_pherl(args.pherl)
    if binary and not Path(binary).is_file():
        ap.error(f"--pherl {binary}: no such file")
    cases = [
        (f"{name}/{kind}", label, fn, config)
        for name, config in CASES.items()
        if name == "highway-3l-1000m-100a" or args.all
        for label, fn, kind in [
            ("batch Env", bench_single, "single"),
            ("batch VecEnv 8 copies, 2 threads", bench_vec, "vec8-2threads"),
            ("PettingZoo dict API", bench_pettingzoo, "single"),
        ]
    ]
    # Rounds alternate Rust and Python and keep each case's best rate: on a shared
    # machine, the best of a few runs is the least disturbed one.
    best = {}
    rust_best = {}

    def keep(store, key, wall, cpu_rate):
        w, c = store.get(key, (0.0, 0.0))
        store[key] = (max(w, wall), max(c, cpu_rate or 0.0))

    for _ in range(args.rounds):
        if binary:
            for case, r in pherl_bench(binary, args.seconds).items():
                keep(rust_best, case, r["agent_steps_per_sec"], r.get("agent_steps_per_cpu_sec"))
        rng = np.random.default_rng(0x5EED)
        for case, label, fn, config in cases:
            n, wall, cpu_s = fn(config, args.seconds, rng)
            keep(best, (case, label), n / wall, n / cpu_s if cpu_s > 0 else None)
    rows = []
    for case, label, _, _ in cases:
        w, c = best[(case, label)]
        rw, rc = rust_best.get(case, (None, None))
        rows.append({
            "case": case,
            "api": label,
            "agent_steps_per_sec": w,
            "agent_steps_per_cpu_sec": c or None,
            "rust_agent_steps_per_sec": rw,
            "rust_agent_steps_per_cpu_sec": rc or None,
        })
    rust = {case: {"agent_steps_per_sec": w, "agent_steps_per_cpu_sec": c}
            for case, (w, c) in rust_best.items()}
    if args.json:
        for row in rows:
            print(json.dumps(row))
        return
    print(f"{'case':36s} {'API':34s} {'agent-steps/s':>14s} {'vs Rust':>8s} "
          f"{'per CPU-s':>12s} {'vs Rust':>8s}")
    for row in rows:
        rw, rc = row["rust_agent_steps_per_sec"], row["rust_agent_steps_per_cpu_sec"]
        ratio = f"{row['agent_steps_per_sec'] / rw:8.2f}" if rw else f"{'-':>8s}"
        c = row["agent_steps_per_cpu_sec"]
        cratio = f"{c / rc:8.2f}" if rc and c else f"{'-':>8s}"
        print(f"{row['case']:36s} {row['api']:34s} {row['agent_steps_per_sec']:14.0f} {ratio} "
              f"{(c or 0):12.0f} {cratio}")
    for case, r in rust.items():
        if args.all or case.startswith("highway"):
            print(f"{case:36s} {'pherl bench env (Rust)':34s} {r['agent_steps_per_sec']:14.0f} "
                  f"{'':8s} {(r.get('agent_steps_per_cpu_sec') or 0):12.0f}")


if __name__ == "__main__":
    main()
