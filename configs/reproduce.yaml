# `pherl reproduce configs/reproduce.yaml`: the evaluation protocol of thesis chapter 6
# on pherl's simulator — 5 seeds × 10 trials per method and scenario (§6.4
# "Experimental Reproducibility", "Varying parameters"), the four methods of §6.2, the
# training budgets of Tables 6.6, 6.10 and 6.14 (1e6 agent-steps; 5e6 for the grid, with
# early stopping after 5 evaluations without improvement, every 1e5 steps).
#
# Trial grid (the thesis states only that trials vary the vehicle count, capped at 100 on
# the highway, and the insertion speed, capped at 20 m/s): vehicle counts from sparse to
# the cap crossed with insertion speeds 5–20 m/s. `vehicles` is per flow at junctions
# (Tables 6.7, 6.11: up to 100 on each incoming leg).
#
# Wall time (docs/results/reproduce-full.md): 4.8, 4.9 and 5.1 min in three runs of one
# binary on 2026-12-24 on the 2-core development machine (an AMD EPYC of family 26, Zen 5)
# with nothing else running (289, 293 and 305 s, 544-576 s of CPU), for the 12 training
# runs (2 learned methods x 3 scenarios x 2 profiles, seven of them stopped early) and
# the 1500 evaluation runs. On the Zen 4 machine of 2026-12-21 the same code, with the
# same result bytes, took 12.3-17.8 min (1428-1985 s of CPU; that machine's own speed
# varied by 39 %).
# The trainings run two at a time on one core each (`parallel_trainings: 0`, longest
# first), with tables and checkpoints byte-identical to training one after the other;
# the four TD3 grid runs (3e6-5e6 agent-steps each) are most of it, 95 % of it SGD.
output: results/reproduce
seeds: [0, 1, 2, 3, 4]
methods: [builtin, heuristic, irl, perl, neutral, best_rule]
# Both reward profiles (pherl_env::RewardProfile): as_printed (eq. 6.6-6.8 as printed)
# and aligned (every step costs: junction step penalty -1 as eq. 6.6, highway MAD term
# weighted 0.5); aligned trains and evaluates under profiles/aligned/.
reward_profiles: [as_printed, aligned]
threads: 0                # evaluation and training threads; 0 = every core
parallel_trainings: 0     # trainings at once, each on threads/parallel_trainings threads; 0 = one per thread, 1 = one after the other
metrics:
  recovery_tolerance: 0.1   # §6.3.4
  equilibrium_warmup: 10
  # §6.3.1 "we normalize our pheromone values in the range 0 to 1 (from -1 to +1)": shift
  # reads v as (v + 1)/2 (the text's map); per_step_minmax (each step's range over the
  # zones) and clip0 (max(v, 0)) are the other readings. Gini, entropy and recovery time follow it.
  pheromone_scale: shift
scenarios:
  - name: highway           # §6.4.1, Table 6.15: 3 lanes, 1000 m, 4 zones per lane
    scenario:
      kind: highway
      lanes: 3
      length: 1000
      max_agents: 100
    trials:
      - {vehicles: 20, depart_speed: 5}
      - {vehicles: 20, depart_speed: 20}
      - {vehicles: 40, depart_speed: 10}
      - {vehicles: 40, depart_speed: 20}
      - {vehicles: 60, depart_speed: 5}
      - {vehicles: 60, depart_speed: 15}
      - {vehicles: 80, depart_speed: 10}
      - {vehicles: 80, depart_speed: 20}
      - {vehicles: 100, depart_speed: 15}
      - {vehicles: 100, depart_speed: 20}
    snapshot_steps: [1, 100, 150]
    learn:
      algorithm: ppo        # Table 6.6
      total_steps: 1000000
      eval_every: 100000
      early_stop_patience: 5
  - name: intersection      # §6.4.2, Table 6.16: 2 incoming legs of 100 m
    scenario:
      kind: intersection
      max_agents_per_flow: 100
    trials:
      - {vehicles: 20, depart_speed: 5}
      - {vehicles: 20, depart_speed: 20}
      - {vehicles: 40, depart_speed: 10}
      - {vehicles: 40, depart_speed: 20}
      - {vehicles: 60, depart_speed: 5}
      - {vehicles: 60, depart_speed: 15}
      - {vehicles: 80, depart_speed: 10}
      - {vehicles: 80, depart_speed: 20}
      - {vehicles: 100, depart_speed: 15}
      - {vehicles: 100, depart_speed: 20}
    snapshot_steps: [1, 100, 150]   # Figures 6.11-6.13
    learn:
      algorithm: td3        # Table 6.10
      total_steps: 1000000
      eval_every: 100000
      early_stop_patience: 5
  - name: grid              # §6.4.3, Table 6.17: 2×2 intersections, 12 legs
    scenario:
      kind: grid
      rows: 2
      cols: 2
      max_agents_per_flow: 100
    trials:
      - {vehicles: 20, depart_speed: 5}
      - {vehicles: 20, depart_speed: 20}
      - {vehicles: 40, depart_speed: 10}
      - {vehicles: 40, depart_speed: 20}
      - {vehicles: 60, depart_speed: 5}
      - {vehicles: 60, depart_speed: 15}
      - {vehicles: 80, depart_speed: 10}
      - {vehicles: 80, depart_speed: 20}
      - {vehicles: 100, depart_speed: 15}
      - {vehicles: 100, depart_speed: 20}
    snapshot_steps: [1, 50, 250]    # Figures 6.16-6.18
    learn:
      algorithm: td3        # Table 6.14
      total_steps: 5000000
      eval_every: 500000
      early_stop_patience: 5
      td3: {buffer_size: 5000000, learning_starts: 180000, epsilon_decay_steps: 500000}   # epsilon over 1/10 of the budget, as the 1e6-step default
