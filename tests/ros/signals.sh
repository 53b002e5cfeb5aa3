#!/usr/bin/env bash
# Clean shutdown: each node gets SIGINT 10 times and SIGTERM 10 times (20 per signal in all),
# at seeded random moments 0.2-2.0 s after start (during start-up, idle, discovery), and must be
# gone within 1 s of each. Runs inside the caller's network namespace (tests/ros/run.sh).
# Usage: tests/ros/signals.sh BIN_DIR PARAMS_FILE
set -uo pipefail
BIN="$1"; PARAMS="$2"
RANDOM=42
worst=0; fails=0; n=0
for node in global_planner_node mpc_node; do
  for sig in INT TERM; do
    for k in $(seq 1 10); do
      "$BIN/$node" --ros-args --params-file "$PARAMS" --log-level warn >/dev/null 2>&1 &
      pid=$!
      sleep "$(printf '0.%03d' $((200 + RANDOM % 800)))"
      [ $((RANDOM % 2)) -eq 0 ] && sleep 1
      t0=$(date +%s%N)
      kill -s "$sig" "$pid" 2>/dev/null
      gone=0
      for _ in $(seq 1 200); do
        if ! kill -0 "$pid" 2>/dev/null; then gone=1; break; fi
        sleep 0.005
      done
      t1=$(date +%s%N)
      ms=$(( (t1 - t0) / 1000000 ))
      n=$((n + 1))
      if [ "$gone" -ne 1 ] || [ "$ms" -gt 1000 ]; then
        echo "  $node SIG$sig run $k: still running after ${ms} ms"
        fails=$((fails + 1))
        kill -9 "$pid" 2>/dev/null
      fi
      [ "$ms" -gt "$worst" ] && worst=$ms
      wait "$pid" 2>/dev/null
    done
  done
done
echo "signals: $n stops, slowest ${worst} ms, $fails over 1 s"
[ "$fails" -eq 0 ]
