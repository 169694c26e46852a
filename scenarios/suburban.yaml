# uavtl scenario: suburban (ITU-R P.1410 parameters: docs/model.md, section 2; schema in docs/scenario-schema.md)
name: suburban
description: "suburban city, 1 km x 1 km, 7-site hexagonal cluster"
seed: 0
area_m: 1000
altitude_m: 100
cell_size_m: 10
city:
  alpha: 0.1
  beta: 750
  gamma_m: 8
  height_cap_m: 90
sites:
  height_m: 25
  positions_m: [[500, 500], [846.4, 700], [500, 900], [153.6, 700], [153.6, 300], [500, 100], [846.4, 300]]
