#!/usr/bin/env bash
# Runs every check and test of the project: Rust (fmt, clippy, unit/integration/property tests,
# doc tests, benches compile) and the ROS 2 tests against a real rclpy peer (tests/ros/run.sh:
# creates the Python venv from PyPI on first use, needs python3.11 or 3.12, cmake via pip, a C
# compiler, and root for `unshare -n`), and a short fuzz run of every cargo-fuzz target
# (tests/fuzz/smoke.sh: installs cargo-fuzz from crates.io when missing; nightly, or stable with
# RUSTC_BOOTSTRAP=1). Installs rustfmt/clippy if rustup is present and they are missing.
# Then the Ray campaign test (tests/ray/run.sh: a venv with Ray from PyPI, a local two-worker
# cluster in `unshare -n`). RISK_GUIDANCE_SKIP_FUZZ=1 skips the fuzz smoke,
# RISK_GUIDANCE_SKIP_ROS=1 the ROS part, RISK_GUIDANCE_SKIP_RAY=1 the Ray test (none is allowed
# with CI=true).
# The real-DEM tests read ../shared/data/dem (or $RISK_GUIDANCE_DATA_DIR); with CI=true their
# absence is a failure, otherwise they are skipped with a printed reason.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo not found: installing the Rust toolchain with rustup" >&2
  curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
  # shellcheck disable=SC1091
  . "$HOME/.cargo/env"
fi
if command -v rustup >/dev/null 2>&1; then
  rustup component list --installed 2>/dev/null | grep -q '^rustfmt' || rustup component add rustfmt
  rustup component list --installed 2>/dev/null | grep -q '^clippy' || rustup component add clippy
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --release --all-targets --locked -- -D warnings
echo "== cargo test"
cargo test --release --locked --all-targets
echo "== doc tests"
cargo test --release --locked --doc
echo "== benches compile"
cargo bench --locked --no-run
if [ "${RISK_GUIDANCE_SKIP_FUZZ:-0}" = "1" ] && [ "${CI:-}" != "true" ]; then
  echo "== fuzz smoke skipped (RISK_GUIDANCE_SKIP_FUZZ=1)"
else
  echo "== fuzz smoke (cargo fuzz, 4 targets x 25 s)"
  tests/fuzz/smoke.sh 25
fi
if [ "${RISK_GUIDANCE_SKIP_ROS:-0}" = "1" ] && [ "${CI:-}" != "true" ]; then
  echo "== ROS 2 tests skipped (RISK_GUIDANCE_SKIP_ROS=1)"
else
  echo "== ROS 2 tests (rclpy peer, loopback-only network namespace)"
  tests/ros/run.sh
fi
if [ "${RISK_GUIDANCE_SKIP_RAY:-0}" = "1" ] && [ "${CI:-}" != "true" ]; then
  echo "== Ray campaign test skipped (RISK_GUIDANCE_SKIP_RAY=1)"
else
  echo "== Ray campaign test (local two-worker cluster, loopback-only network namespace)"
  tests/ray/run.sh
fi
echo "all tests passed"
