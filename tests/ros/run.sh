#!/usr/bin/env bash
# The ROS 2 tests: builds the nodes, sets up the Python peer (tests/ros/setup_venv.sh), exports
# the default scenario for the harness, and runs tests/ros/test_ros.py, tests/ros/test_mavlink.py
# (the MAVLink bridge against a pymavlink peer) and the launch-file check inside a private
# network namespace with only loopback (DDS and MAVLink never leave the machine).
# Needs root (unshare -n), as on the development machines and in CI.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT="$PWD"
OUT="${RISK_GUIDANCE_ROS_OUT:-$ROOT/target/ros-tests}"
VENV="${RISK_GUIDANCE_ROS_VENV:-$ROOT/.ros-venv}"
mkdir -p "$OUT"

cargo build --release --locked --bins
tests/ros/setup_venv.sh "$VENV"
./target/release/risk-guidance export --out "$OUT/export" >/dev/null
# A real DEM for the strict end-to-end case (skipped with a message when the DEMs are absent;
# tests/run.sh fails under CI=true without them).
DEM_EXPORT=""
if ./target/release/risk-guidance export --scenario config/scenarios/baja.yaml --out "$OUT/export_baja" >/dev/null 2>&1; then
  DEM_EXPORT="$OUT/export_baja"
elif [ "${CI:-}" = "true" ]; then
  echo "the real DEMs are required under CI=true (../shared/data/dem)" >&2; exit 1
else
  echo "== real-DEM harness case skipped: ../shared/data/dem not found"
fi

echo "== simulate --bag read back with rosbags"
"$VENV/bin/python" tests/ros/test_sim_bag.py

echo "== launch file: static check"
"$VENV/bin/python" tests/ros/check_launch.py

echo "== rclpy harness (unshare -n, loopback only)"
export ROOT OUT VENV DEM_EXPORT
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
unshare -n bash -c '
  set -euo pipefail
  ip link set lo up
  cd "$ROOT"
  "$VENV/bin/python" -u tests/ros/test_ros.py --bin-dir target/release --params config/params.yaml \
    --export "$OUT/export" --msg-dir msg/msg --out "$OUT" ${DEM_EXPORT:+--dem-export $DEM_EXPORT} \
    --data-dir "${RISK_GUIDANCE_DATA_DIR:-$ROOT/../shared/data/dem}" \
    ${RISK_GUIDANCE_ROS_CASE:+--case $RISK_GUIDANCE_ROS_CASE}
  echo "== introspection from plain rclpy: parameters, /rosout, QoS, logs"
  (cd tests/ros && "$VENV/bin/python" -u test_introspect.py --bin-dir "$ROOT/target/release" \
    --params "$ROOT/config/params.yaml" --export "$OUT/export" --out "$OUT")
  echo "== mavlink_bridge against a pymavlink ArduPlane / PX4 peer (loopback UDP)"
  (cd tests/ros && "$VENV/bin/python" -u test_mavlink.py --bin-dir "$ROOT/target/release" \
    --params "$ROOT/config/params.yaml" --export "$OUT/export" --out "$OUT/mavlink")
  echo "== clean shutdown: SIGINT and SIGTERM, 20 each, within 1 s"
  tests/ros/signals.sh target/release config/params.yaml
'
echo "== split deployment under network faults (4 namespaces of its own, veths, userspace lossy link)"
tests/ros/split.sh target/release config/params.yaml "$OUT/export" "$OUT/split" "$VENV"
