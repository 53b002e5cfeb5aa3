#!/usr/bin/env bash
# The split deployment under network faults (tests/ros/test_split.py). Creates four network
# namespaces of its own — rg_gs (ground station: planner), rg_air (aircraft: MPC), rg_sim
# (simulator: rclpy plant, radar feed, clock, goal) and rg_sw (a switch joining the three over
# veth pairs: tests/ros/netem_switch.py, a userspace switch that impairs the ground<->air link,
# since these kernels have no sch_netem) — with addresses only on those veths and no route
# anywhere else, runs the test from rg_sim, and deletes every namespace on exit (the veths go
# with them). Nothing is bridged to the machine's own interfaces. Needs root, the release binaries, the ROS venv and an
# exported scenario.
# Usage: tests/ros/split.sh BIN_DIR PARAMS EXPORT_DIR OUT_DIR VENV [test_split.py options]
set -euo pipefail
BIN="$1" PARAMS="$2" EXPORT="$3" OUT="$4" VENV="$5"
mkdir -p "$OUT"
cd "$(dirname "$0")/../.."
TAG="rg$$"
GS="${TAG}_gs" AIR="${TAG}_air" SIM="${TAG}_sim" SW="${TAG}_sw"
CONTROL="$(mktemp /tmp/rg_link.XXXX.json)"
SWITCH_PID=""
cleanup() {
  [ -n "$SWITCH_PID" ] && kill "$SWITCH_PID" 2>/dev/null || true
  rm -f "$CONTROL"
  for ns in "$GS" "$AIR" "$SIM" "$SW"; do ip netns del "$ns" 2>/dev/null || true; done
}
trap cleanup EXIT
for ns in "$GS" "$AIR" "$SIM" "$SW"; do
  ip netns add "$ns"
  ip -n "$ns" link set lo up
done
i=1
for ns in "$GS" "$AIR" "$SIM"; do
  port="p_${ns##*_}"
  ip link add "eth_$TAG" netns "$ns" type veth peer name "$port" netns "$SW"
  ip -n "$ns" link set "eth_$TAG" name eth0
  ip -n "$ns" addr add "10.77.0.$i/24" dev eth0
  ip -n "$ns" link set eth0 up
  # DDS discovery multicast (SPDP) goes out on the test link.
  ip -n "$ns" route add 224.0.0.0/4 dev eth0
  ip -n "$SW" link set "$port" promisc on up
  i=$((i + 1))
done
echo "== namespaces: $GS 10.77.0.1 (planner), $AIR 10.77.0.2 (MPC), $SIM 10.77.0.3 (harness), switch $SW"
echo '{"loss": 0.0, "delay_ms": 0.0}' > "$CONTROL"
ip netns exec "$SW" "$VENV/bin/python" -u tests/ros/netem_switch.py --ports p_gs,p_air,p_sim \
  --impair p_gs,p_air --control "$CONTROL" --max-s 1000 > "$OUT/netem_switch.log" 2>&1 &
SWITCH_PID=$!
# Bounded wait until the switch has bound its ports (it prints a ready line).
for _ in $(seq 1 100); do
  grep -q "netem_switch: ready" "$OUT/netem_switch.log" 2>/dev/null && break
  kill -0 "$SWITCH_PID" 2>/dev/null || { cat "$OUT/netem_switch.log" >&2; echo "netem_switch.py exited" >&2; exit 1; }
  sleep 0.2
done
grep -q "netem_switch: ready" "$OUT/netem_switch.log" || { echo "netem_switch.py not ready after 20 s" >&2; exit 1; }
# The whole run is bounded: a hung DDS stack cannot keep CI waiting.
timeout 900 ip netns exec "$SIM" "$VENV/bin/python" -u tests/ros/test_split.py \
  --bin-dir "$BIN" --params "$PARAMS" --export "$EXPORT" --out "$OUT" \
  --ground-ns "$GS" --air-ns "$AIR" \
  --link-control "$CONTROL" "${@:6}"
