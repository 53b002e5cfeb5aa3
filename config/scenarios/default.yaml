# The embedded default scenario: synthetic mountain belt (48 x 36 km at 30 m) with one
# meandering valley, three radars patrolling roads on the plains north and south.
# Positions: ENU map metres from the centre of the south-west DEM cell. Headings: ENU yaw (deg).
name: default-synthetic
terrain:
  synthetic:
    rows: 1200
    cols: 1600
    cell_size_m: 30.0
    seed: 7
    plain_elevation_m: 300.0
    relief_m: 1500.0
    belt_half_width_frac: 0.45
    valley_y_frac: [0.5]
    valley_floor_m: [700.0, 820.0]
    valley_floor_half_width_m: 450.0
    valley_wall_width_m: 1800.0
    meander_amplitude_m: 3500.0
    meander_wavelength_m: 26000.0
    noise_wavelength_m: 9000.0
  # Where the synthetic belt lies on the Earth (for autopilot links and exports): UTM 13N, the
  # map origin at about 39.0 N 106.2 W, in the paper's N39W106 tile. Not a real terrain there.
  georef:
    epsg: 32613
    origin_easting_m: 396000.0
    origin_northing_m: 4318000.0
uav:
  speed_kmh: 600.0
  omega_max_deg_s: 25.0
  vz_max_m_s: 8.0
  h_min_agl_m: 35.0
  h_max_agl_m: 250.0
mission:
  start: { x_m: 2000.0, y_m: 22138.0, agl_m: 80.0 }
  goal: { x_m: 46000.0, y_m: 16823.0, agl_m: 80.0 }
  goal_radius_m: 500.0
radars:
  - id: north-west
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[6000.0, 33500.0], [16000.0, 34000.0], [24000.0, 33000.0]]
  - id: south
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[18000.0, 2500.0], [30000.0, 3000.0], [40000.0, 2000.0]]
  - id: north-east
    antenna_agl_m: 15.0
    speed_m_s: 8.0
    mode: ping_pong
    route: [[30000.0, 33000.0], [38000.0, 34500.0], [45000.0, 33500.0]]
patrol_randomization:
  waypoint_jitter_m: 300.0
  dwell_max_s: 20.0
  start_phase_max_m: 2000.0
sim:
  altitude_model: strict
  sample_hz: 10.0
