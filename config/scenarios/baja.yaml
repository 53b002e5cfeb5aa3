# Real terrain: Sierra San Pedro Martir escarpment, Baja California (ASTER GDEM v2 30 m, UTM 11N),
# 19 x 22 km. Three radars patrol roads on the high plateau to the east; the aircraft flies
# north to south through the western lowlands. The direct line crosses ground the northern
# plateau radar overlooks; the escarpment foot is masked.
# Positions: ENU map metres from the centre of the DEM's south-west cell.
name: baja-aster30
terrain:
  dem: baja_sspm_aster30m.tif
mission:
  start: { x_m: 1500.0, y_m: 21900.0, agl_m: 80.0 }
  goal: { x_m: 2500.0, y_m: 1500.0, agl_m: 80.0 }
  goal_radius_m: 500.0
radars:
  - id: plateau-north
    route: [[9000.0, 17000.0], [9300.0, 14910.0], [10500.0, 12500.0]]
  - id: plateau-south
    route: [[13000.0, 9500.0], [14100.0, 7860.0], [15000.0, 5500.0]]
  - id: plateau-north-east
    route: [[15000.0, 21000.0], [16500.0, 19500.0], [17500.0, 17000.0]]
# The area is a fifth of the paper's zones: smaller patrol perturbations than the default.
patrol_randomization:
  waypoint_jitter_m: 150.0
  dwell_max_s: 20.0
  start_phase_max_m: 1000.0
