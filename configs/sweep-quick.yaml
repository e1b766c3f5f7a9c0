# `pherl sweep configs/sweep-quick.yaml`: a small sweep in about a minute on 2 cores —
# PERL's evaporation × diffusion on the quick profile's three scenarios (the `aligned`
# reward only, PERL against the neutral baseline). Each cell is a full reproduce run of
# the base config with the overrides below; see configs/sweep-sensitivity.yaml for the
# study whose numbers are in docs/results/sensitivity.md.
base: reproduce-quick.yaml          # relative to this file
output: results/sweep-quick
set:                                # the same in every cell
  methods: [perl, neutral]
  reward_profiles: [aligned]
  record: []
axes:                               # dotted keys into the base config; `*` = every scenario
  - key: scenarios.*.scenario.pheromone.evaporation
    name: evaporation
    values: [0.25, 0.75]
  - key: scenarios.*.scenario.pheromone.diffusion
    name: diffusion
    range: {from: 0.25, to: 0.75, count: 2}
search: grid                        # or {random: {samples: 8, seed: 0}}
report:
  metrics: [simulation_time, mean_travel_time, mean_waiting_time]
  best_by: simulation_time
