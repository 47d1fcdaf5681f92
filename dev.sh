#!/usr/bin/env bash
# One entry point that sets everything up on a fresh machine, then runs a job.
#   ./dev.sh demo   the main job: simulator + the three nodes over DDS, recorded to a bag
#   ./dev.sh test   the test suite (what CI runs) and the linter
# The virtual environment lives in $CONI_VENV (default: .venv next to this file).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${CONI_VENV:-$here/.venv}"
job="${1:-}"
shift || true

setup() {
  if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
  fi
  "$venv/bin/python" -m pip install -q --upgrade pip
  "$venv/bin/python" -m pip install -q -e "$here[ros,test]"
}

case "$job" in
  demo)
    setup
    cd "$here"
    "$venv/bin/coni-tracker-demo" --out out/demo "$@"
    echo "plots and metrics in $here/out/demo"
    ;;
  test)
    setup
    cd "$here"
    "$venv/bin/ruff" check .
    "$venv/bin/python" -m pytest -q -m "not slow" "$@"
    ;;
  *)
    echo "usage: $0 {demo|test} [args...]" >&2
    exit 2
    ;;
esac
