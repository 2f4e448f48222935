#!/usr/bin/env bash
# Runs every cargo-fuzz target (or the TARGETs named) for SECONDS each
# (default 60) and prints a table of executions, corpus sizes and findings.
#
#   scripts/fuzz.sh [SECONDS] [TARGET ...]
#   RUNS=10000000 scripts/fuzz.sh 0 serve_message   # a number of executions, not a time
#
# Environment: RUNS (executions per target instead of SECONDS), MAX_LEN
# (longest input, default 65536), SANITIZER (cargo fuzz's -s: address by
# default; `none` for the safe-Rust targets runs several times faster).
#
# The corpus is kept in the repository (fuzz/corpus/TARGET/, new inputs are
# written there: commit what it grows); fuzz/seeds/TARGET/ holds hand-picked
# starting inputs. A crash is saved under fuzz/artifacts/TARGET/ and makes the
# script exit 1: turn it into a regression test (tests/properties.rs), fix it,
# and keep the input in the corpus.
#
# cargo-fuzz is installed from crates.io if missing; it needs nightly flags,
# which RUSTC_BOOTSTRAP=1 enables on a stable toolchain.
set -euo pipefail
secs=${1:-60}
shift || true
max_len=${MAX_LEN:-65536}
sanitizer=${SANITIZER:-address}
cd "$(dirname "$0")/../fuzz"

if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "== installing cargo-fuzz" >&2
  cargo install cargo-fuzz --locked
fi
export RUSTC_BOOTSTRAP=1

if [ $# -gt 0 ]; then
  targets="$*"
else
  targets=$(cargo fuzz list)
fi
if [ -n "${RUNS:-}" ]; then
  budget=(-runs="$RUNS")
  budget_text="$RUNS runs"
else
  budget=(-max_total_time="$secs")
  budget_text="${secs} s"
fi
echo "== building ${targets//$'\n'/, } (sanitizer $sanitizer)" >&2
for t in $targets; do
  cargo fuzz build -s "$sanitizer" "$t" >&2
done

found=0
rows=""
for t in $targets; do
  mkdir -p "corpus/$t"
  log=$(mktemp)
  rc=0
  echo "== $t for $budget_text" >&2
  start=$(date +%s)
  cargo fuzz run -s "$sanitizer" "$t" "corpus/$t" "seeds/$t" -- \
    "${budget[@]}" -max_len="$max_len" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    > "$log" 2>&1 || rc=$?
  took=$(( $(date +%s) - start ))
  runs=$(grep -oE 'Done [0-9]+ runs' "$log" | tail -1 | grep -oE '[0-9]+' || true)
  [ -n "$runs" ] || runs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' | tail -1 || echo 0)
  corpus=$(find "corpus/$t" -type f | wc -l)
  if [ "$rc" = 0 ]; then
    verdict="no crash"
  else
    verdict="CRASH (exit $rc): see fuzz/artifacts/$t/"
    found=1
    grep -E "panicked|ERROR|SUMMARY" "$log" | head -5 >&2 || true
  fi
  rows+="| $t | $runs | $took s | $corpus | $verdict |"$'\n'
  rm -f "$log"
done

printf '| target | executions | time | corpus files | findings |\n|---|---:|---:|---:|---|\n%s' "$rows"
exit "$found"
