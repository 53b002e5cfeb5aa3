#!/usr/bin/env bash
# The Ray campaign test: creates (once) a venv with Ray from PyPI, then runs
# tests/ray/test_ray_campaign.py inside a new network namespace with only loopback (the Ray
# head, its two worker nodes and the driver never see the machine's interfaces).
# Needs python3.11 or 3.12, root (unshare -n) and target/release/risk-guidance.
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV="${RISK_GUIDANCE_RAY_VENV:-$PWD/.ray-venv}"
STAMP_IN="$(sha256sum "$0" | cut -d' ' -f1)"
if ! [ -f "$VENV/.stamp" ] || [ "$(cat "$VENV/.stamp")" != "$STAMP_IN" ]; then
  PY=""
  for c in python3.11 python3.12; do
    if command -v "$c" >/dev/null 2>&1; then PY="$c"; break; fi
  done
  [ -n "$PY" ] || { echo "tests/ray: need python3.11 or python3.12" >&2; exit 1; }
  rm -rf "$VENV"
  "$PY" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet 'ray==2.61.0' 'pyyaml>=6'
  echo "$STAMP_IN" > "$VENV/.stamp"
fi
[ -x target/release/risk-guidance ] || cargo build --release --locked --bin risk-guidance
exec unshare -n -- bash -c '
  set -euo pipefail
  ip link set lo up
  # Ray must not write into the user home of the machine running the test.
  export RAY_TMPDIR="$(mktemp -d /tmp/rg_ray_tmp.XXXX)"
  trap "rm -rf \"$RAY_TMPDIR\"" EXIT
  export HOME="$RAY_TMPDIR/home" TMPDIR="$RAY_TMPDIR"
  mkdir -p "$HOME"
  export RAY_USAGE_STATS_ENABLED=0
  timeout 1200 "$0" tests/ray/test_ray_campaign.py
' "$VENV/bin/python"
