# Highway with a dynamic blockage (thesis §6.4.1): `pherl train configs/highway.yaml`.
# Every value below is the default (the thesis's where it gives one); delete a line to
# keep the default. Unknown keys and out-of-range values are errors.
scenario:
  kind: highway
  length: 1000              # m, Table 6.2: 1000 or 1500
  lanes: 3                  # Table 6.2: 2, 3 or 5
  zones_per_lane: 4         # Table 6.5 "number of zones"; 250 m each here (§4.2.2)
  max_agents: 100           # agent slots, Table 6.2: 20 or 100
  max_steps: 3600           # truncation (§6.4 "Simulation termination")
  step_length: 1.0          # s per simulation step
  mask_unsafe_lane_changes: true   # also mask (and penalise) changes the safety check refuses (§5.4.3); false: refused silently
  control: agents           # agents | builtin (the "SUMO" baseline, §6.2.1)
  vehicle:
    max_speed: 20           # m/s, Table 6.2 (also the road's speed limit)
    accel: 4                # m/s², Table 6.2
    decel: 4                # m/s², Table 6.2
    length: 5               # m (§6.4 "approximately 5 meters")
    min_gap: 2.5            # m (SUMO default)
    tau: 1.0                # s, Krauss reaction time (SUMO default)
    sigma: 0.5              # Krauss dawdling (SUMO default; 0 = deterministic)
  demand:                   # varied across the 10 trials (§6.4 "Varying parameters")
    vehicles: 100           # <= max_agents
    depart_speed: 20        # m/s at insertion
    headway: 2.0            # s between departures on one lane
    depart_lanes: round_robin  # round_robin | random
  blockage:                 # Table 6.4, drawn from each episode's seed
    count: 1
    length_min: 200         # m, size U(200, 300)
    length_max: 300
    position_min: 750       # m, location U(750, 1000)
    position_max: 1000
    anchor: end             # the location is the blockage's downstream end (SUMO convention)
    start_time_min: 10      # s (the thesis gives no range for the start time)
    start_time_max: 60
    duration_min: 10        # s, duration U(10, UNTIL END)
    duration_max: null      # null = until the end of the episode
  pheromone:                # Table 6.5
    in_observation: true    # Table 4.1 method 3 (IRL: false)
    in_reward: true         # Table 4.1 method 4 (IRL: false)
    beta: 1.0               # MAD multiplier (§4.2.4)
    evaporation: 0.5        # j, eq. 4.4
    diffusion: 0.5          # k, eq. 4.5
    update_every: 1         # steps (Algorithm 1 line 12)
    init: random            # random (U[-1, 1)) | zero | {values: [...]} (§4.2.1)
    empty_zone: evaporate   # evaporate (towards 0) | hold | {deposit: x}
    multi_influencer: mean_of_influencers  # | sequential
    pad: own                # missing lane beside reads as own zone | {value: x}
    features: null          # null = speed + acceleration (§6.4.1)
    waiting_time_max: 100   # s, bound of the waiting-time feature if listed
  reward:                   # eq. 6.6
    step_penalty: -1.0      # every step not yet at the end
    illegal_penalty: -0.1   # each intended illegal action
