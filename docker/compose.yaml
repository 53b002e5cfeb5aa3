# Planner, MPC and the rclpy harness on one private network (no host networking). The harness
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
  harness:
    <<: *common
    depends_on: [planner, mpc]
    command: ["python3", "-u", "tests/ros/test_ros.py", "--external-nodes", "--case", "e2e",
              "--bin-dir", "target/release", "--params", "config/params.yaml",
              "--export", "/ws/export", "--msg-dir", "msg/msg", "--out", "/tmp/ros-tests"]

networks:
  dds:
    internal: true
