# uavtl scenario: snarm_2km, a preset matching the public code of Zeng et al., "Simultaneous
# navigation and radio mapping for cellular-connected UAV with deep reinforcement learning"
# (SNARM): 2 km x 2 km, 7 sites at 25 m, 20 dBm per sector at 2 GHz, 8-element ULA with 10 deg
# downtilt, Rician K = 15 dB, SIR (no noise), min_outage association, 1000 samples, 10 m grid.
# The issue gives one Rician K for the preset, so both LoS and NLoS links use it.
name: snarm_2km
description: "SNARM preset: 2 km x 2 km, 7 sites, SIR, min_outage association"
seed: 0
area_m: 2000
altitude_m: 100
cell_size_m: 10
city:
  alpha: 0.3
  beta: 300
  gamma_m: 50
  height_cap_m: 90
sites:
  height_m: 25
  positions_m: [[1000, 1000], [1577.4, 1333], [1000, 1666.7], [422.6, 1333.3], [422.6, 666.7], [1000, 333.3], [1577.4, 666.7]]
bands:
  sub6:
    frequency_ghz: 2
    tx_power_dbm: 20
    path_loss: {model: uma_av}
    fading:
      los: {model: rician, k_db: 15}
      nlos: {model: rician, k_db: 15}
    array: {type: ula, n_vertical: 8, n_horizontal: 1, tilt_deg: 10}
map:
  samples: 1000
  association: min_outage
  noise: false
