#!/usr/bin/env python3
"""RLlib PPO (new API stack) on pherl's small highway with one shared policy, through
pherl.rllib.PherlMultiAgentEnv.

Not part of the test run (python/tests_real has RLlib's one-iteration smoke test). Ray
and torch are several GB; after `scripts/test`, its cached venv of them runs this file:

    PYTHONPATH=target/scripts-test/real-site $(scripts/real-venv)/bin/python \
        examples/python/rllib_ppo.py --iterations 20

or, in a venv of its own: `pip install "ray[rllib]" torch && pip install .`.

RLlib's generic ParallelPettingZooEnv is not used: it fixes the agent set at the first
reset, while pherl's vehicles keep entering. Prints the learning curve (mean return per
vehicle per iteration). Add env runners (`--runners N`) to step envs in parallel
processes, or point `ray.init` at a cluster.
"""

from __future__ import annotations

import argparse
import time

import ray
from ray.rllib.algorithms.ppo import PPOConfig

import pherl.rllib

CONFIG = """
kind: highway
lanes: 2
max_agents: 20
mask_unsafe_lane_changes: true
demand: {vehicles: 20}
blockage: {start_time_max: 10}
"""
VEHICLES = 20


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--runners", type=int, default=0, help="env-runner processes (0: in the driver)")
    p.add_argument("--batch", type=int, default=1000, help="env steps per training batch")
    args = p.parse_args()

    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1")
    pherl.rllib.register("pherl")
    config = (
        PPOConfig()
        .environment("pherl", env_config={"config": CONFIG})
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda aid, ep, **kw: "shared")
        .env_runners(num_env_runners=args.runners)
        # the batch counts env steps; each holds about 10 vehicles' agent-steps here
        .training(train_batch_size_per_learner=args.batch, minibatch_size=256, num_epochs=2,
                  lr=1e-3, gamma=0.99)
    )
    algo = config.build_algo() if hasattr(config, "build_algo") else config.build()
    t0 = time.time()
    for i in range(args.iterations):
        r = algo.train()
        er = r.get("env_runners", {})
        ret = er.get("episode_return_mean", float("nan"))
        print(f"iter {i + 1:3d}  episodes {er.get('num_episodes', 0):4d}  "
              f"return/vehicle {ret / VEHICLES:8.1f}  ({time.time() - t0:.0f} s)", flush=True)
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
