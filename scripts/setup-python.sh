#!/usr/bin/env bash
# Installs the Python package (`pip install ./python`: pyo3 + maturin, an
# abi3 wheel) with what its tests need (pytest, jsonschema, dask) into a
# virtual environment kept outside the clone: $CONTEXTFLOW_PY_VENV, else
# ${XDG_CACHE_HOME:-~/.cache}/contextflow/venv-py. The wheel's Rust build
# also lives there (target-python/), so a fresh clone rebuilds only what
# changed. A missing or half-built environment is made afresh.
#
# Prints one line: the environment's python. With --python, only prints it
# (making the environment if missing, without building the package).
set -euo pipefail
cd "$(dirname "$0")/.."
CACHE=${XDG_CACHE_HOME:-$HOME/.cache}/contextflow
VENV=${CONTEXTFLOW_PY_VENV:-$CACHE/venv-py}
TOOLS=(maturin==1.16.0 pytest==9.2.0 jsonschema==4.26.0 dask==2026.11.0)
ok() { [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import maturin, pytest, jsonschema, dask' 2>/dev/null; }
if ! ok; then
  echo "setup-python: making $VENV" >&2
  rm -rf "$VENV"
  mkdir -p "$(dirname "$VENV")"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --upgrade pip >&2
  "$VENV/bin/pip" install --quiet "${TOOLS[@]}" >&2
fi
if [ "${1:-}" = --python ]; then
  echo "$VENV/bin/python"
  exit 0
fi
echo "setup-python: building and installing ./python (about 2 minutes the first time)" >&2
# maturin must be on PATH for pip's build hook; --locked keeps python/Cargo.lock.
PATH="$VENV/bin:$PATH" CARGO_TARGET_DIR="$CACHE/target-python" MATURIN_PEP517_ARGS="--locked" \
  "$VENV/bin/pip" install --quiet --no-build-isolation --force-reinstall --no-deps ./python >&2
echo "$VENV/bin/python"
