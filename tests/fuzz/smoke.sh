#!/usr/bin/env bash
# A short fuzz run of every target (about 25 s each), part of tests/run.sh. Needs cargo-fuzz
# (installed here from crates.io when missing) and a nightly toolchain, or stable with
# RUSTC_BOOTSTRAP=1 when no nightly is installed. A crash fails the run and leaves the input
# in tests/fuzz/artifacts/<target>/.
# Usage: tests/fuzz/smoke.sh [seconds per target]
set -euo pipefail
cd "$(dirname "$0")/../.."
SECS="${1:-25}"
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "fuzz smoke: installing cargo-fuzz from crates.io" >&2
  cargo install cargo-fuzz --locked
fi
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  FUZZ=(cargo +nightly fuzz)
else
  echo "fuzz smoke: no nightly toolchain; using stable with RUSTC_BOOTSTRAP=1" >&2
  export RUSTC_BOOTSTRAP=1
  FUZZ=(cargo fuzz)
fi
# Seeds: the committed tiny inputs plus the project's own configuration files. The scenario
# seeds leave out paper_scale.yaml: it is valid and generates a 3601 x 3601 terrain (13 M cells),
# which takes about the whole 20 s per-input limit in the instrumented build (a CI run timed
# out on it); it is still fuzzed when a longer run passes config/scenarios itself.
SCEN_SEEDS="$(mktemp -d)"
for f in config/scenarios/*.yaml; do
  [ "$(basename "$f")" = paper_scale.yaml ] || cp "$f" "$SCEN_SEEDS/"
done
declare -A EXTRA=([geotiff]="" [cdr_messages]="" [params_file]="config" [scenario]="$SCEN_SEEDS")
LOG="$(mktemp)"
trap 'rm -f "$LOG"; rm -rf "$SCEN_SEEDS"' EXIT
for t in geotiff cdr_messages params_file scenario; do
  mkdir -p "tests/fuzz/corpus/$t" "tests/fuzz/seeds/$t"
  echo "== fuzz $t (${SECS} s)"
  rc=0
  # shellcheck disable=SC2086
  "${FUZZ[@]}" run --fuzz-dir tests/fuzz "$t" "tests/fuzz/corpus/$t" "tests/fuzz/seeds/$t" ${EXTRA[$t]} -- \
    -max_total_time="$SECS" -timeout=20 -rss_limit_mb=4096 -max_len=65536 -print_final_stats=1 \
    >"$LOG" 2>&1 || rc=$?
  grep -E "^(#[0-9]+[[:space:]]+DONE|stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+== ERROR|SUMMARY|Test unit written|.*panicked)" "$LOG" || true
  if [ "$rc" -ne 0 ]; then
    tail -40 "$LOG"
    echo "fuzz $t: failed with exit $rc (crash input in tests/fuzz/artifacts/$t/)"
    exit 1
  fi
done
echo "fuzz smoke: no crash"
