# `pherl reproduce configs/reproduce-quick.yaml`: the whole chapter-6 pipeline in a few
# seconds on 2 cores — every method (builtin, heuristic, IRL, PERL), every scenario,
# training, evaluation over seeds × trials, tables, findings, plots and report.md.
#
# It is a smoke profile, not a reproduction: 2 seeds × 3 trials instead of 5 × 10, small
# demand, and learned policies trained for 3e4–6e4 agent-steps (the thesis trains
# 1e6 / 5e6). Its numbers exercise the code; configs/reproduce.yaml is the protocol.
output: results/reproduce-quick
seeds: [0, 1]
methods: [builtin, heuristic, irl, perl, neutral, best_rule]
# Both reward profiles (as_printed, aligned; see configs/reproduce.yaml).
reward_profiles: [as_printed, aligned]
threads: 0                # evaluation and training threads; 0 = every core
parallel_trainings: 0     # trainings at once, each on threads/parallel_trainings threads; 0 = one per thread, 1 = one after the other
metrics:
  recovery_tolerance: 0.1   # §6.3.4: back within ±0.1 of the pre-blockage Gini
  equilibrium_warmup: 10
  # §6.3.1 "we normalize our pheromone values in the range 0 to 1 (from -1 to +1)": shift
  # reads v as (v + 1)/2 (the text's map); per_step_minmax (each step's range over the
  # zones) and clip0 (max(v, 0)) are the other readings. Gini, entropy and recovery time follow it.
  pheromone_scale: shift
scenarios:
  - name: highway
    scenario:
      kind: highway
      lanes: 3
      length: 1000
      max_agents: 30
      max_steps: 600
      demand: {vehicles: 30, depart_speed: 20}
      blockage: {start_time_min: 10, start_time_max: 30}
    trials:               # (vehicles, insertion speed m/s)
      - {vehicles: 15, depart_speed: 10}
      - {vehicles: 20, depart_speed: 15}
      - {vehicles: 30, depart_speed: 20}
    snapshot_steps: [1, 30, 60]
    learn:
      algorithm: ppo
      total_steps: 60000
      num_envs: 2
      eval_every: 20000
      eval_episodes: 2
      seed: 1
      ppo: {train_batch_size: 2000, minibatch_size: 128, sgd_iters: 10, lr: 0.001}
  - name: intersection
    scenario:
      kind: intersection
      max_agents_per_flow: 20
      max_steps: 600
      demand: {vehicles_per_flow: 20, depart_speed: 20}
    trials:               # (vehicles per flow, insertion speed m/s)
      - {vehicles: 10, depart_speed: 10}
      - {vehicles: 15, depart_speed: 15}
      - {vehicles: 20, depart_speed: 20}
    snapshot_steps: [1, 50, 100]
    learn:
      algorithm: td3
      total_steps: 30000
      num_envs: 2
      eval_every: 10000
      eval_episodes: 2
      seed: 1
      td3: {buffer_size: 30000, learning_starts: 2000, batch_size: 128, epsilon_decay_steps: 15000}
  - name: grid
    scenario:
      kind: grid
      rows: 2
      cols: 2
      max_agents_per_flow: 15
      max_steps: 600
      demand: {vehicles_per_flow: 15, depart_speed: 20}
    trials:
      - {vehicles: 8, depart_speed: 10}
      - {vehicles: 12, depart_speed: 15}
      - {vehicles: 15, depart_speed: 20}
    snapshot_steps: [1, 50, 150]
    learn:
      algorithm: td3
      total_steps: 30000
      num_envs: 2
      eval_every: 10000
      eval_episodes: 2
      seed: 1
      td3: {buffer_size: 30000, learning_starts: 2000, batch_size: 128, epsilon_decay_steps: 15000}
# Runs recorded step by step for the replay viewer: replays/<scenario>/<method>-s<seed>-t<trial>.{ndjson,html}
record:
  - {scenario: highway, method: perl, seed: 0, trial: 2}
  - {scenario: intersection, method: heuristic}
