#!/usr/bin/env bash
# Runs every cargo-fuzz target for SECONDS each (default 60) and prints a
# table of executions, corpus sizes and findings.
#
#   scripts/fuzz.sh [SECONDS]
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
cd "$(dirname "$0")/../fuzz"

if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "== installing cargo-fuzz" >&2
  cargo install cargo-fuzz --locked
fi
export RUSTC_BOOTSTRAP=1

targets=$(cargo fuzz list)
echo "== building ${targets//$'\n'/, }" >&2
cargo fuzz build >&2

found=0
rows=""
for t in $targets; do
  mkdir -p "corpus/$t"
  log=$(mktemp)
  rc=0
  echo "== $t for ${secs}s" >&2
  cargo fuzz run "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$secs" -max_len=65536 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    > "$log" 2>&1 || rc=$?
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
  rows+="| $t | $runs | $secs s | $corpus | $verdict |"$'\n'
  rm -f "$log"
done

printf '| target | executions | time | corpus files | findings |\n|---|---:|---:|---:|---|\n%s' "$rows"
exit "$found"
