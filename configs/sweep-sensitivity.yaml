# `pherl sweep configs/sweep-sensitivity.yaml`: the PERL sensitivity study of
# docs/results/sensitivity.md — evaporation (j, eq. 4.4) × diffusion (k, eq. 4.5) × what
# agents deposit (§4.2.5's features) on the three thesis scenarios, 27 cells. The thesis
# fixes j = k = 0.5 "at half of their maximum values" (§6.4) and never varies them; this
# asks how much that choice matters.
#
# Each cell trains PERL on the quick profile's scenarios with 5–7× its budgets (2e5
# agent-steps at the junctions, 3e5 on the highway; the protocol's are 1e6 / 5e6) under
# the `aligned` reward, and evaluates it over 3 seeds × 3 trials. About 10 minutes on
# 2 cores.
base: reproduce-quick.yaml
output: results/sweep-sensitivity
seeds: [0, 1, 2]
set:
  methods: [perl]
  reward_profiles: [aligned]
  record: []
  scenarios.highway.learn.total_steps: 300000
  scenarios.highway.learn.eval_every: 100000
  scenarios.intersection.learn.total_steps: 200000
  scenarios.intersection.learn.eval_every: 50000
  scenarios.intersection.learn.td3.buffer_size: 100000
  scenarios.intersection.learn.td3.epsilon_decay_steps: 100000
  scenarios.grid.learn.total_steps: 200000
  scenarios.grid.learn.eval_every: 50000
  scenarios.grid.learn.td3.buffer_size: 100000
  scenarios.grid.learn.td3.epsilon_decay_steps: 100000
axes:
  - key: scenarios.*.scenario.pheromone.evaporation
    name: evaporation
    values: [0.25, 0.5, 0.75]
  - key: scenarios.*.scenario.pheromone.diffusion
    name: diffusion
    values: [0.25, 0.5, 0.75]
  # What each agent deposits: speed alone, speed and acceleration (the thesis's highway
  # choice), or those and its waiting time (the thesis's junction choice, §6.4).
  - key: scenarios.*.scenario.pheromone.features
    name: deposit
    values: [[speed], [speed, acceleration], [speed, acceleration, waiting_time]]
report:
  metrics: [simulation_time, mean_travel_time, mean_waiting_time, pheromone_gini]
  best_by: simulation_time
