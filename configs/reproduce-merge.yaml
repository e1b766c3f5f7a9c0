# `pherl reproduce configs/reproduce-merge.yaml`: the chapter-6 protocol on the merge of
# docs/EXTENDING.md (a scenario the thesis does not evaluate, so the report has no thesis
# column for it). A smoke profile: 2 seeds × 2 trials, PPO trained for 4000 agent-steps.
output: results/reproduce-merge
seeds: [0, 1]
methods: [builtin, heuristic, irl, perl]
scenarios:
  - name: merge
    scenario:
      kind: merge
      max_agents_per_flow: 15
      max_steps: 300
      demand: {vehicles_per_flow: 15, depart_speed: 15}
    trials:               # (vehicles per flow, insertion speed m/s)
      - {vehicles: 10, depart_speed: 10}
      - {vehicles: 15, depart_speed: 15}
    snapshot_steps: [1, 30]
    learn:
      algorithm: ppo
      total_steps: 4000
      num_envs: 2
      eval_every: 2000
      eval_episodes: 1
      seed: 1
      ppo: {train_batch_size: 1000, minibatch_size: 128, sgd_iters: 4}
