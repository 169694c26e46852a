# A small city for the examples (schema: docs/scenario-schema.md): 400 m x 400 m, 40 x 40 cells,
# four sites at 15 m below buildings up to 90 m, 1000 fading samples per cell, so its two maps
# build in about a second. At mmWave (15 dBm per sector) 44 % of the cells fail: flying straight
# at the goal succeeds from 33 % of 300 evaluation starts, the oracle from all. Keys left out take
# the defaults of docs/scenario-schema.md.
name: small_city
description: "example city, 400 m x 400 m, 4 street-level sites"
seed: 0
area_m: 400
cell_size_m: 10
city:
  alpha: 0.4
  beta: 400
  gamma_m: 50
  height_cap_m: 90
sites:
  height_m: 15
  positions_m: [[100, 100], [300, 100], [100, 300], [300, 300]]
bands:
  sub6:
    tx_power_dbm: 26.0
  mmwave:
    tx_power_dbm: 15.0
map:
  samples: 1000
mission:
  goal_m: [320, 340]
  goal_half_width_m: 20
  max_steps: 60
  failure_budget: 5
