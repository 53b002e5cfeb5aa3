# Planner, MPC and the rclpy harness on one private network (no host networking); the MAVLink
# bridge under the `autopilot` profile. The harness
# drives /clock, so both nodes run with use_sim_time; it runs the end-to-end case with the nodes
# started here (--external-nodes: no restarts) and exits non-zero on a failed check.
#   docker compose -f docker/compose.yaml up --build --abort-on-container-exit --exit-code-from harness
x-common: &common
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    ROS_DOMAIN_ID: "42"
  networks: [dds]

services:
  planner:
    <<: *common
    command: ["./target/release/global_planner_node", "--ros-args", "--params-file", "config/params.yaml",
              "-p", "use_sim_time:=true", "-p", "dem:=/ws/export/terrain.tif"]
  mpc:
    <<: *common
    command: ["./target/release/mpc_node", "--ros-args", "--params-file", "config/params.yaml",
              "-p", "use_sim_time:=true", "-p", "dem:=/ws/export/terrain.tif"]
  # The autopilot link, for a real or SITL autopilot on this network (not part of the harness
  # run, whose simulated aircraft publishes the odometry itself):
  #   docker compose -f docker/compose.yaml --profile autopilot up planner mpc bridge
  # with ArduPilot SITL sending to it, e.g. sim_vehicle.py -v ArduPlane --out=udp:bridge:14550
  bridge:
    <<: *common
    profiles: [autopilot]
    command: ["./target/release/mavlink_bridge", "--ros-args", "--params-file", "config/params.yaml",
              "-p", "dem:=/ws/export/terrain.tif", "-p", "mavlink_url:=udpin:0.0.0.0:14550",
              "-p", "autopilot:=ardupilot"]
    expose: ["14550/udp"]
  harness:
    <<: *common
    depends_on: [planner, mpc]
    command: ["python3", "-u", "tests/ros/test_ros.py", "--external-nodes", "--case", "e2e",
              "--bin-dir", "target/release", "--params", "config/params.yaml",
              "--export", "/ws/export", "--msg-dir", "msg/msg", "--out", "/tmp/ros-tests"]

networks:
  dds:
    internal: true
