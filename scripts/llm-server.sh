#!/usr/bin/env bash
# Runs the LLM path against a real llama.cpp server on 127.0.0.1:
#   scripts/llm-server.sh [SAMPLE]     set up, start, evaluate SAMPLE instructions, stop
# Prints how many replies checked directly, after repair, or fell back, and
# the boundary F1 of the LLM path. CI does not run it (see README).
set -euo pipefail
cd "$(dirname "$0")/.."
SAMPLE=${1:-30}
PORT=${CONTEXTFLOW_LLM_PORT:-8089}
VENV=${CONTEXTFLOW_LLM_VENV:-.venv-llm}
MODEL=$(scripts/setup-llm.sh)
"$VENV/bin/python" -m llama_cpp.server --model "$MODEL" --host 127.0.0.1 --port "$PORT" \
  --n_ctx 8192 --chat_format gemma > target/llm-server.log 2>&1 &
SERVER=$!
trap 'kill $SERVER 2>/dev/null || true' EXIT
for _ in $(seq 1 120); do
  if curl -sf "http://127.0.0.1:$PORT/v1/models" >/dev/null; then break; fi
  if ! kill -0 $SERVER 2>/dev/null; then echo "llm-server: the server exited; see target/llm-server.log" >&2; exit 1; fi
  sleep 1
done
cargo run --release --quiet -- eval-instantiate --llm "http://127.0.0.1:$PORT" --model gemma-3-270m --sample "$SAMPLE"
