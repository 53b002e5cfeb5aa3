# ROS 2 parameters of global_planner_node and mpc_node (the defaults; MODEL.md values).
#
# The model (terrain, UAV limits, radar equation, RCS, Risk-A* and MPC parameters) comes from
# `scenario` (a scenario YAML; "" = the embedded default, config/scenarios/default.yaml) with
# `dem` replacing its terrain. Any key of the scenario's uav / radar / rcs / planner / mpc / sim
# sections may be overridden here with the same nesting, e.g.
#     mpc:
#       weights:
#         risk: 2.0
# Unknown keys in a node's own section are errors that name the key; keys under /** that a
# node does not use are ignored by it.
# The altitude model is the scenario's `sim.altitude_model`: `strict` by default (flyable
# references, terrain-following MPC, the h_min floor proven along the predicted path); `clip`
# (-p sim.altitude_model:=clip) is the paper's idealisation, for reproducing its tables only.
/**:
  ros__parameters:
    use_sim_time: false          # follow /clock (rosgraph_msgs/Clock)
    frame_id: map                # frame of every position in and out (REP-103 ENU)
    scenario: ""                 # scenario YAML for terrain and model; "" = embedded default
    dem: ""                      # GeoTIFF DEM replacing the scenario's terrain; "" = keep
    data_dir: ""                 # where relative DEM names in the scenario resolve
    accept_empty_track_array: false  # true: an empty RadarTrackArray means "no radar known"
    id_churn_dwell_s: 5.0        # id-set changes sooner than this after the last are rejected [s]
    track_future_tolerance_s: 1.0  # a track stamped further ahead of the node clock is rejected [s]; a zero stamp = now
    radar_max_speed_m_s: 0.0     # radars' maximum speed [m/s]: caps predictions, grows each track's uncertainty with its age (0 = unknown: point tracks)
    track_drop_s: 0.0            # tracks older than this are no longer extrapolated [s] (0 = never)

global_planner_node:
  ros__parameters:
    replan_deviation_m: 1000.0   # replan when a track is this far from its plan-time prediction [m]
    replan_lag_s: 30.0           # replan when the aircraft is this far behind the reference's schedule (now minus the planned ETA of its closest point) [s], at most once per this interval; 0 = never
    replan_on_fallback_s: 0.0    # replan when the MPC reports an update without a feasible rollout (mpc_status MODE_FALLBACK), at most once per this interval [s]; 0 = never (default: on Big Tujunga it led into view more often than out, docs/RESULTS.md session 19)
    replan_on_uncovered_s: 6.0   # replan when the MPC certified no rollout for every position the uncertain radars may reach (mpc_status uncertainty_uncovered), at most once per this interval [s]; 0 = never (docs/RESULTS.md session 23)
    replan_min_interval_s: 1.0   # minimum time between two plan starts [s]
    goal_agl_m: 80.0             # goal height above ground [m] (goal pose z is ignored)
    state_timeout_s: 5.0         # do not plan from a state older than this [s]
    startup_wait_s: 5.0          # wait (wall) for radar tracks before the first plan [s]
    goal_durability: volatile    # goal_pose reader: volatile (any publisher) or transient_local (a latched goal survives a restart)

mpc_node:
  ros__parameters:
    control_period_s: 3.0        # MPC update period = prediction step dt [s]
    state_timeout_s: 1.0         # older state: safe holding turn [s]
    track_timeout_s: 30.0        # older tracks are used but reported stale [s]
    startup_wait_s: 5.0          # wait (wall) for state, path and tracks after (re)start [s]
    loiter_turn_fraction: 0.5    # safe behaviour: level turn at this fraction of omega_max
    goal_radius_m: -1.0          # < 0: the scenario's goal radius [m]
    publish_twist: false         # also publish geometry_msgs/TwistStamped
    twist_topic: cmd_vel
    # A reference_path arriving while another is in force is tried on the next update and
    # adopted when it is at most this many times as long as what is left of the current one,
    # or when the update on it restores a cover the current one has lost (docs/MODEL.md §8);
    # 1e6 = adopt every path.
    sim:
      replan_max_detour: 2.0

mavlink_bridge:
  ros__parameters:
    mavlink_url: "udpin:127.0.0.1:14550"  # udpin:HOST:PORT (listen, answer the sender) or udpout:HOST:PORT
    autopilot: ardupilot         # ardupilot (GUIDED, MAV_CMD_GUIDED_CHANGE_*) or px4 (Offboard, SET_POSITION_TARGET_GLOBAL_INT)
    target_system: 0             # autopilot system id (0: the first autopilot heartbeat's)
    target_component: 0          # autopilot component id (0: learn it)
    system_id: 1                 # the bridge's own system id (a companion shares the vehicle's)
    component_id: 191            # MAV_COMP_ID_ONBOARD_COMPUTER
    lookahead_s: 4.5             # commanded rates are integrated over this into heading / altitude targets [s]
    link_timeout_s: 3.0          # no autopilot heartbeat for this long: link lost, no setpoints [s, wall]
    command_timeout_s: 10.0      # a guidance command older than this is not sent; the PX4 stream stops [s, wall]
    heartbeat_period_s: 1.0      # own HEARTBEAT period [s, wall]
    stream_period_s: 0.2         # PX4 setpoint stream period (PX4 needs > 2 Hz) [s, wall]
    ack_timeout_s: 0.5           # resend an unacknowledged ArduPilot command after this [s, wall]
    max_retries: 2               # ... at most this many times
    child_frame_id: base_link    # odometry child frame
