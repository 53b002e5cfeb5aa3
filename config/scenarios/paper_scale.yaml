# Paper-scale scenario: a seeded synthetic 1° tile (3601 x 3601 cells at 30 m, 108 x 108 km)
# with one meandering valley crossing it west to east; a ~92 km mission along it (the paper's
# routes are ~93 km). Radars: two patrol the plains north and south, 27-35 km from the valley;
# two patrol roads inside the mountain belt 11-14 km from it.
# Positions: ENU map metres from the centre of the south-west DEM cell. Headings: ENU yaw (deg).
name: paper-scale-synthetic
terrain:
  synthetic:
    rows: 3601
    cols: 3601
    cell_size_m: 30.0
    seed: 11
    plain_elevation_m: 300.0
    relief_m: 1500.0
    belt_half_width_frac: 0.27
    valley_y_frac: [0.5]
    valley_floor_m: [650.0, 900.0]
    valley_floor_half_width_m: 450.0
    valley_wall_width_m: 1800.0
    meander_amplitude_m: 3500.0
    meander_wavelength_m: 26000.0
    noise_wavelength_m: 9000.0
uav:
  speed_kmh: 600.0
  omega_max_deg_s: 25.0
  vz_max_m_s: 8.0
  h_min_agl_m: 35.0
  h_max_agl_m: 250.0
mission:
  start: { x_m: 6000.0, y_m: 54000.0, agl_m: 80.0 }
  goal: { x_m: 98000.0, y_m: 54000.0, agl_m: 80.0 }
  goal_radius_m: 500.0
radars:
  - id: north-plain
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[20000.0, 88000.0], [45000.0, 89000.0], [70000.0, 87500.0]]
  - id: south-plain
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[35000.0, 20000.0], [60000.0, 19500.0], [85000.0, 21000.0]]
  - id: north-ridge
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[30000.0, 67000.0], [38000.0, 68000.0]]
  - id: south-ridge
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[66000.0, 42000.0], [74000.0, 41000.0]]
patrol_randomization:
  waypoint_jitter_m: 300.0
  dwell_max_s: 20.0
  start_phase_max_m: 2000.0
sim:
  altitude_model: strict
  sample_hz: 10.0
