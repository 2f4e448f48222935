#!/usr/bin/env bash
# The adversarial-size suite: every reader fed an input 10x to 100x past
# normal, each run timed and its peak memory measured, against a stated
# budget: at most max(1 s, 1 s per MB of input) and 200 MB. Prints a table
# (pasted into docs/bad-input.md) and exits 1 if any input is over budget or any
# command ends other than as expected (a panic, a crash, the wrong exit code).
#
#   scripts/adversarial.sh            # build, generate inputs in a temporary folder, measure
#   KEEP=1 scripts/adversarial.sh     # keep the inputs (their folder is printed)
#
# Needs python3 (inputs) and GNU time (installed from Debian's `time` if missing).
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x /usr/bin/time ]; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq time
fi

echo "== build" >&2
cargo build --release --locked -p contextflow-cli >&2
bin=target/release/contextflow

work=$(mktemp -d)
[ "${KEEP:-}" = 1 ] || trap 'rm -rf "$work"' EXIT
echo "== inputs in $work" >&2
"$bin" run --demo --seed 13 --trace "$work/demo.jsonl" > /dev/null
python3 scripts/adversarial_inputs.py "$work" "$work/demo.jsonl"
head -c 131072 "$work/instruction_1mb.txt" > "$work/instruction_128k.txt"
mkdir -p "$work/rules_10000" && mv "$work/rules_10000.yaml" "$work/rules_10000/"

budget_mb=200
failed=0
printf '| input | size | command | exit | time | peak memory | budget |\n|---|---:|---|---:|---:|---:|---|\n'
# measure NAME INPUT EXPECTED_EXIT COMMAND...
measure() {
  local name=$1 input=$2 want=$3
  shift 3
  local size
  size=$(du -sb "$input" | cut -f1)
  local stdin=/dev/null
  [ "${STDIN_FROM:-}" ] && stdin=$STDIN_FROM
  local rc=0
  /usr/bin/time -f '%e %M' -o "$work/time.txt" "$@" < "$stdin" > "$work/out.txt" 2> "$work/err.txt" || rc=$?
  read -r secs kb < <(tail -1 "$work/time.txt")
  local mb=$((kb / 1024))
  local allowed
  allowed=$(python3 -c "print(max(1.0, $size / 1e6))")
  local verdict=ok
  if ! python3 -c "import sys; sys.exit(0 if $secs <= $allowed and $mb <= $budget_mb else 1)"; then
    verdict="OVER (≤ ${allowed} s, ≤ ${budget_mb} MB)"
    failed=1
  fi
  if [ "$rc" != "$want" ]; then
    verdict="exit $rc, expected $want: $(head -c 300 "$work/err.txt")"
    failed=1
  fi
  if grep -q "panicked" "$work/err.txt"; then
    verdict="PANIC"
    failed=1
  fi
  printf '| %s | %s | `%s` | %s | %.2f s | %d MB | %s |\n' \
    "$name" "$(numfmt --to=iec "$size")" "$(echo "${*:2}" | sed "s|$work/||g")" "$rc" "$secs" "$mb" "$verdict"
}

wf=contracts/examples/sink_trace.cf
for n in 1000 5000 20000 200000; do
  measure "packet, $n unknown labels" "$work/packet_unknown_$n.json" 2 \
    "$bin" decide --workflow "$wf" --evidence "$work/packet_unknown_$n.json"
done
measure "valid packet, 10 MB observation" "$work/packet_valid_10mb.json" 0 \
  "$bin" decide --workflow "$wf" --evidence "$work/packet_valid_10mb.json"
measure "trace, 1,000,000 records" "$work/trace_1m.jsonl" 0 \
  "$bin" replay "$work/trace_1m.jsonl"
measure "rule set, 10,000 rows" "$work/rules_10000" 1 \
  "$bin" check "$work/rules_10000"
measure "scene, 100 rooms" "$work/scene_100_rooms.yaml" 0 \
  "$bin" scene "$work/scene_100_rooms.yaml"
STDIN_FROM="$work/instruction_128k.txt" measure "instruction, 128 KiB (the limit)" "$work/instruction_128k.txt" 0 \
  "$bin" instantiate -
STDIN_FROM="$work/instruction_1mb.txt" measure "instruction, 1 MB (refused)" "$work/instruction_1mb.txt" 2 \
  "$bin" instantiate -

if [ "$failed" = 0 ]; then
  echo "all inputs within budget" >&2
else
  echo "some inputs over budget or failed" >&2
fi
exit "$failed"
