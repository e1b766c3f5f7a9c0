# The pheromone field on its own: `pherl demo configs/field-demo.yaml`.
#
# The example of thesis §4.2.7 (Figure 4.6): a 3-lane road, each lane cut into 4 zones
# (l<lane>z<zone>, zone 0 at the entry). Diffusion runs from each zone to the one behind it
# (the zone ahead influences the zone behind, §4.2.6). Traffic flows freely until step 10,
# when a blockage appears in lane 1, zone 3: the vehicles there crawl and brake, and the
# signal spreads backwards through lane 1 while the other lanes stay high.
seed: 7
steps: 30
show_every: 10
graph:
  zones: [l0z0, l0z1, l0z2, l0z3, l1z0, l1z1, l1z2, l1z3, l2z0, l2z1, l2z2, l2z3]
  edges: [[l0z1, l0z0], [l0z2, l0z1], [l0z3, l0z2], [l1z1, l1z0], [l1z2, l1z1], [l1z3, l1z2], [l2z1, l2z0], [l2z2, l2z1], [l2z3, l2z2]]
field:
  evaporation: 0.5      # j, eq. 4.4
  diffusion: 0.5        # k, eq. 4.5
  update_every: 1
  init: random          # U[-1, 1), seeded
  empty_zone: evaporate # an empty zone decays toward 0
features:               # §6.4.1: speed and acceleration, both counted positively
  - {name: speed, min: 0, max: 20}
  - {name: acceleration, min: -4, max: 4}
deposits:
  - {zone: l0z0, agents: 3, features: [20, 0]}
  - {zone: l0z1, agents: 3, features: [20, 0]}
  - {zone: l0z2, agents: 3, features: [20, 0]}
  - {zone: l0z3, agents: 3, features: [20, 0]}
  - {zone: l1z0, agents: 3, features: [20, 0]}
  - {zone: l1z1, agents: 3, features: [20, 0]}
  - {zone: l1z2, agents: 3, features: [20, 0]}
  - {zone: l1z3, until: 10, agents: 3, features: [20, 0]}
  - {zone: l1z3, from: 10, agents: 6, features: [1, -3]}   # the blockage
  - {zone: l2z0, agents: 3, features: [20, 0]}
  - {zone: l2z1, agents: 3, features: [20, 0]}
  - {zone: l2z2, agents: 3, features: [20, 0]}
  - {zone: l2z3, agents: 3, features: [20, 0]}
