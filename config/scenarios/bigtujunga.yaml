# Real terrain: San Gabriel Mountains, Big Tujunga (SRTM 30 m, UTM 11N), 36 x 19 km.
# Three radars patrol ridge roads; the aircraft crosses from the western foothills eastwards.
# Positions: ENU map metres from the centre of the DEM's south-west cell.
name: bigtujunga-srtm30
terrain:
  dem: srtm_bigtujunga30m_utm11.tif
mission:
  start: { x_m: 2000.0, y_m: 7500.0, agl_m: 80.0 }
  goal: { x_m: 33000.0, y_m: 8000.0, agl_m: 80.0 }
  goal_radius_m: 500.0
radars:
  - id: north-ridge
    route: [[13500.0, 15500.0], [15390.0, 15900.0], [17500.0, 16300.0]]
  - id: north-west
    route: [[9000.0, 17500.0], [11000.0, 18500.0], [13000.0, 18000.0]]
  - id: north-east
    route: [[30500.0, 18000.0], [32460.0, 18300.0], [34500.0, 17800.0]]
