# The base config of the sweep tests (tests/it/sweep.rs, python/tests/test_sweep_ray.py):
# PERL (a short TD3 training) and builtin on a small intersection.
seeds: [0, 1]
methods: [builtin, perl]
reward_profiles: [aligned]
scenarios:
  - name: intersection
    scenario:
      kind: intersection
      max_agents_per_flow: 6
      max_steps: 200
      demand: {vehicles_per_flow: 6}
    trials:
      - {vehicles: 4, depart_speed: 10}
      - {vehicles: 6, depart_speed: 15}
    snapshot_steps: [1]
    learn:
      algorithm: td3
      total_steps: 1500
      num_envs: 1
      eval_every: 1500
      eval_episodes: 1
      td3: {buffer_size: 1500, learning_starts: 200, batch_size: 32}
