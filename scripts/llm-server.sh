#!/usr/bin/env bash
# Runs the LLM path against a real llama.cpp server on 127.0.0.1:
#   scripts/llm-server.sh [SAMPLE [OFFSET]]
# sets up, starts the server, evaluates SAMPLE FGR2R val_seen instructions
# (evenly spaced, starting at OFFSET; default 30 from 0) and stops it.
# Prints how many replies checked directly, after repair, or fell back; the
# boundary F1 and landmark recall of the LLM path beside the offline
# instantiator's on the same instructions; seconds and tokens per
# instruction. CI does not run it (about ten minutes; see docs/llm.md).
set -euo pipefail
cd "$(dirname "$0")/.."
SAMPLE=${1:-30}
OFFSET=${2:-0}
PORT=${CONTEXTFLOW_LLM_PORT:-8089}
SETUP=$(scripts/setup-llm.sh)
PYTHON=$(echo "$SETUP" | sed -n 1p)
MODEL=$(echo "$SETUP" | tail -n 1)
mkdir -p target
"$PYTHON" -m llama_cpp.server --model "$MODEL" --host 127.0.0.1 --port "$PORT" \
  --n_ctx 8192 --chat_format gemma > target/llm-server.log 2>&1 &
SERVER=$!
trap 'kill $SERVER 2>/dev/null || true' EXIT
for _ in $(seq 1 120); do
  if curl -sf "http://127.0.0.1:$PORT/v1/models" >/dev/null; then break; fi
  if ! kill -0 $SERVER 2>/dev/null; then echo "llm-server: the server exited; see target/llm-server.log" >&2; exit 1; fi
  sleep 1
done
cargo run --release --quiet -- eval-instantiate --llm "http://127.0.0.1:$PORT" --model gemma-3-270m --sample "$SAMPLE" --offset "$OFFSET" --timeout 120
