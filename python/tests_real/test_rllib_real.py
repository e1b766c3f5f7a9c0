"""RLlib PPO, the real package (new API stack), training through pherl.rllib's
multi-agent env with one shared policy: RLlib's own env runner, episode bookkeeping
(agents arriving mid-episode, `__all__`) and learner. What the stand-in base class of
python/tests/test_rllib.py cannot show. One small iteration, a local Ray on 127.0.0.1."""

from __future__ import annotations

import math

from ray.rllib.algorithms.ppo import PPOConfig

import pherl.rllib

# The small highway of pherl_cases, its episodes cut at 150 steps, so that one training
# batch holds several whole episodes.
CONFIG = """
scenario:
  kind: highway
  max_agents: 30
  max_steps: 150
  demand: {vehicles: 30, depart_speed: 15}
"""
BATCH = 400  # env steps per training batch (each step: every active vehicle's agent-step)


def test_rllib_ppo_trains_an_iteration_with_a_shared_policy(local_ray):
    name = pherl.rllib.register("pherl-smoke")
    config = (
        PPOConfig()
        .environment(name, env_config={"config": CONFIG})
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda aid, ep, **kw: "shared")
        .env_runners(num_env_runners=0)
        .learners(num_learners=0)
        .rl_module(model_config={"fcnet_hiddens": [32, 32]})
        .training(train_batch_size_per_learner=BATCH, minibatch_size=256, num_epochs=1)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    runners = result["env_runners"]
    assert runners["num_env_steps_sampled"] >= BATCH
    assert runners["num_episodes"] >= 1
    ret = runners["episode_return_mean"]
    assert math.isfinite(ret), ret
    # Every vehicle is an agent of the shared policy, entering mid-episode: all 30 slots
    # were seen, with many agent-steps per env step.
    slots = pherl.rllib.PherlMultiAgentEnv({"config": CONFIG}).possible_agents
    assert set(runners["num_agent_steps_sampled"]) == set(slots)
    assert runners["num_module_steps_sampled"]["shared"] > 5 * runners["num_env_steps_sampled"]
    losses = result["learners"]["shared"]
    assert math.isfinite(losses["total_loss"]) and math.isfinite(losses["vf_loss"]), losses
