# uavtl scenario: dense_urban (ITU-R P.1410 parameters: docs/model.md, section 2; schema in docs/scenario-schema.md)
# Tuned for the validity checks (docs/model.md, section 8): hexagonal grid, ISD 300 m, lattice origin (500, 620), the 13 points at least
# 50 m inside the area; sites at 10 m (below the mean roof height of ~25 m); mmWave 20 dBm per
# sector, sub6 at the 36 dBm default. The denser grid makes sub6 interference zones between the
# sites; the low sites and the lower mmWave power make coverage holes where no site is in view.
name: dense_urban
description: "dense_urban city, 1 km x 1 km, 13-site hexagonal grid (ISD 300 m) of 10 m street-level sites"
seed: 0
area_m: 1000
altitude_m: 100
cell_size_m: 10
city:
  alpha: 0.5
  beta: 300
  gamma_m: 20
  height_cap_m: 90
sites:
  height_m: 10
  positions_m: [[50, 879.8], [200, 620], [350, 879.8], [200, 100.4], [350, 360.2], [500, 620], [650, 879.8], [500, 100.4], [650, 360.2], [800, 620], [950, 879.8], [800, 100.4], [950, 360.2]]
bands:
  mmwave:
    tx_power_dbm: 20.0
