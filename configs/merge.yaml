# A merge (not in the thesis; the worked example of docs/EXTENDING.md): the main road
# `main_in` and the ramp `ramp_in` join into one lane `main_out`; agents yield or go at
# the merge as at the intersection, whose keys (and defaults) it takes.
# `pherl eval configs/merge.yaml --policy builtin|heuristic`, `pherl train configs/merge.yaml`.
scenario:
  kind: merge
  leg_length: 100           # m, each of the three unilane legs
  max_agents_per_flow: 30   # agent slots per incoming leg
  max_steps: 600            # truncation
  demand:
    vehicles_per_flow: 30   # <= max_agents_per_flow
    depart_speed: 15        # m/s
    headway: 2.0            # s between departures of one flow
eval:                       # 2 seeds × 3 trials (vehicles per flow, insertion speed)
  seeds: [0, 1]
  trials:
    - {vehicles: 10, depart_speed: 10}
    - {vehicles: 20, depart_speed: 15}
    - {vehicles: 30, depart_speed: 20}
