#!/usr/bin/env bash
# The project's test command (the README's, and what .ci/run calls): set up the environment, lint, run every test.
# Extra arguments go to pytest, e.g. `scripts/test.sh tests/motors -k crc`.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$IRIS_ROOT"
echo "[test] ruff $(ruff --version | cut -d' ' -f2)"
ruff check .
ruff format --check --diff . >/dev/null || { echo "[test] ruff format would change files: run 'ruff format .'" >&2; ruff format --check . ; exit 1; }
# pytest exits 5 when it collected no test, so an empty run fails here too.
python -m pytest "$@"
