# uavtl scenario: urban (ITU-R P.1410 parameters: docs/model.md, section 2; schema in docs/scenario-schema.md)
# Tuned for the validity checks (docs/model.md, section 8): 7-site hexagonal cluster, ISD 376 m, rotated 22 deg and centred at (635, 417) so
# one site stands just below-left of the goal; sites at 10 m (below the mean roof height of ~19 m);
# mmWave 19 dBm per sector, sub6 at the 36 dBm default. Low sites cut the line-of-sight
# interference that made sub6 fail over a third of the area, and the weaker uptilted mmWave
# beams leave holes above and beside the sites, one of them across the goal approach.
name: urban
description: "urban city, 1 km x 1 km, 7-site hexagonal cluster of 10 m street-level sites"
seed: 0
area_m: 1000
altitude_m: 100
cell_size_m: 10
city:
  alpha: 0.3
  beta: 500
  gamma_m: 15
  height_cap_m: 90
sites:
  height_m: 10
  positions_m: [[286.3, 276.4], [339.2, 648.3], [582, 44.7], [634.8, 416.6], [687.6, 788.5], [930.4, 184.9], [983.3, 556.8]]
bands:
  mmwave:
    tx_power_dbm: 19.0
