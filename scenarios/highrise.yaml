# uavtl scenario: highrise (ITU-R P.1410 parameters: docs/model.md, section 2; schema in docs/scenario-schema.md)
# Tuned for the validity checks (docs/model.md, section 8): 19-site hexagonal cluster (two rings), ISD 250 m, centred on the area, sites
# at 35 m; mmWave 18 dBm per sector, sub6 at the 36 dBm default. In a blocked city sub6 only
# fails where many comparable NLoS links interfere, which needs a dense deployment; the taller
# masts and lower mmWave power keep the mmWave coverage holes at a quarter of the area.
name: highrise
description: "highrise city, 1 km x 1 km, 19-site hexagonal cluster (ISD 250 m) of 35 m sites"
seed: 0
area_m: 1000
altitude_m: 100
cell_size_m: 10
city:
  alpha: 0.5
  beta: 300
  gamma_m: 50
  height_cap_m: 90
sites:
  height_m: 35
  positions_m: [[0, 500], [125, 716.5], [250, 933], [125, 283.5], [250, 500], [375, 716.5], [500, 933], [250, 67], [375, 283.5], [500, 500], [625, 716.5], [750, 933], [500, 67], [625, 283.5], [750, 500], [875, 716.5], [750, 67], [875, 283.5], [1000, 500]]
bands:
  mmwave:
    tx_power_dbm: 18.0
