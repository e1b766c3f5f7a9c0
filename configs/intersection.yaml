# Negotiation at a single unsignalized intersection (thesis §6.4.2):
# `pherl train configs/intersection.yaml`. Every value below is the default.
scenario:
  kind: intersection
  leg_length: 100           # m, Table 6.7 (2 incoming + 2 outgoing unilane legs)
  max_agents_per_flow: 100  # agent slots per incoming leg, Table 6.7
  max_steps: 3600           # truncation (§6.4)
  step_length: 1.0
  control: agents           # agents | builtin (the "SUMO" baseline, §6.2.1)
  vehicle:
    max_speed: 20           # m/s, Table 6.7
    accel: 4                # m/s², Table 6.7
    decel: 4
    length: 5
    min_gap: 2.5
    tau: 1.0
    sigma: 0.5
  demand:                   # varied across trials (§6.4)
    vehicles_per_flow: 100  # <= max_agents_per_flow
    depart_speed: 20        # m/s
    headway: 2.0            # s between departures of one flow
  junction:
    foe_range: 50           # m: a conflicting vehicle this close to its stop line is a foe
  pheromone:                # Table 6.9
    in_observation: true
    in_reward: true
    beta: 1.0
    evaporation: 0.5
    diffusion: 0.5
    update_every: 1
    init: random
    empty_zone: evaporate
    multi_influencer: mean_of_influencers
    pad: own                # exit legs perceive only their own leg (§4.2.3)
    features: null          # null = speed + acceleration + waiting time (§6.4.2)
    waiting_time_max: 100   # s
  reward:                   # eq. 6.7
    arrival_bonus: 5.0
    at_rest_penalty: -0.5
    rest_speed: 0.1         # m/s
    step_penalty: -0.1      # eq. 6.7 as printed. Beware: every step then pays
                            # exp(-beta*MAD) - 0.1 > 0 (about +0.4 even at rest), so a
                            # slower policy collects more reward: TD3 trained on it learns
                            # to linger (measured: random 4844 at 26.4 s travel, always-go
                            # 2600 at 15.2 s). -1.07 is the measured break-even; -1.1 or
                            # lower aligns reward with travel time (eq. 6.6 uses -1).
    illegal_penalty: -0.5
