# Negotiation at interconnected intersections, a 2×2 grid (thesis §6.4.3):
# `pherl train configs/grid.yaml`. Every value below is the default; any N×M works.
scenario:
  kind: grid
  rows: 2
  cols: 2                   # 2×2: 12 unilane legs, 4 straight flows (Table 6.11)
  leg_length: 100           # m
  max_agents_per_flow: 100  # agent slots per flow, Table 6.11
  max_steps: 3600
  step_length: 1.0
  control: agents           # agents | builtin
  vehicle:
    max_speed: 20
    accel: 4
    decel: 4
    length: 5
    min_gap: 2.5
    tau: 1.0
    sigma: 0.5
  demand:
    vehicles_per_flow: 100
    depart_speed: 20
    headway: 2.0
  junction:
    foe_range: 50
  pheromone:                # Table 6.13; every other leg diffuses into incoming legs (§4.2.8)
    in_observation: true
    in_reward: true
    beta: 1.0
    evaporation: 0.5
    diffusion: 0.5
    update_every: 1
    init: random
    empty_zone: evaporate
    multi_influencer: mean_of_influencers
    pad: own
    features: null
    waiting_time_max: 100
  reward:                   # eq. 6.8
    arrival_bonus: 5.0
    at_rest_penalty: -0.5
    rest_speed: 0.1
    step_penalty: -0.1      # eq. 6.7 as printed. Beware: every step then pays
                            # exp(-beta*MAD) - 0.1 > 0 (about +0.4 even at rest), so a
                            # slower policy collects more reward: TD3 trained on it learns
                            # to linger (measured: random 4844 at 26.4 s travel, always-go
                            # 2600 at 15.2 s). -1.07 is the measured break-even; -1.1 or
                            # lower aligns reward with travel time (eq. 6.6 uses -1).
    illegal_penalty: -0.5
