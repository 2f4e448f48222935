#!/usr/bin/env bash
# Writes everything the command prints or records for a fixed set of runs into
# OUT, so two builds can be compared byte for byte (scripts/compare_outputs.py):
# the default benchmark with every aligned agent traced, a generated set, R2R
# val_seen (60 instructions), align, replays of every seventh trace (with the
# shipped rules and with RULES, an edited rule file), reports, run, follow on
# every runtime fixture, the demo, decide and table.
#
#   scripts/outputs.sh REPO OUT [RULES]
#
# REPO is a checkout with target/release/contextflow built; ../shared must
# resolve from it. OUT grows to about 1.2 GB: put it under /tmp.
set -euo pipefail
R=$(cd "$1" && pwd); O=$2; RULES=${3:-}
B=$R/target/release/contextflow
rm -rf "$O"; mkdir -p "$O/replay"
cd "$R"
$B bench -q --out "$O/default" --traces aligned > "$O/default.stdout"
$B bench -q --generate 15 --seed 101 --out "$O/gen" --traces aligned > "$O/gen.stdout"
$B bench -q --env r2r --data ../shared/data --split val_seen --limit 60 --out "$O/r2r" --traces contextflow > "$O/r2r.stdout"
$B align --data ../shared/data --split val_seen --json > "$O/align.json"
for t in $(cd "$O/default/traces" && find . -name '*.jsonl' | sort | awk 'NR%7==0'); do
  n=$(echo "$t" | tr / _)
  $B replay "$O/default/traces/$t" > "$O/replay/$n.txt" 2>&1 || true
  if [ -n "$RULES" ]; then
    $B replay "$O/default/traces/$t" --rules "$RULES" > "$O/replay/edited_$n.txt" 2>&1 || true
    $B replay "$O/default/traces/$t" --json --rules "$RULES" > "$O/replay/editedjson_$n.txt" 2>&1 || true
  fi
done
$B report "$O/default/traces/native/shipped/native-0003/contextflow.jsonl" -o "$O/report1.html"
$B report --bench "$O/default" -o "$O/reportbench.html"
$B run --split native --episode 3 --agent contextflow --trace "$O/run3.jsonl" > "$O/run3.stdout" 2>&1 || true
for f in tests/fixtures/runtime/*.json; do
  $B follow "$f" --trace "$O/follow_$(basename "$f").jsonl" > "$O/follow_$(basename "$f").txt" 2>&1 || true
done
$B run --demo --trace "$O/demo.jsonl" --json > "$O/demo.json" 2>&1 || true
for f in contracts/examples/evidence/*.json; do
  $B decide --workflow contracts/examples/sink_trace.cf --evidence "$f" > "$O/decide_$(basename "$f").txt" 2>&1 || true
  $B decide --json --workflow contracts/examples/sink_trace.cf --evidence "$f" > "$O/decidejson_$(basename "$f").txt" 2>&1 || true
done
$B table > "$O/table.txt"
