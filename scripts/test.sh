#!/usr/bin/env bash
# Run every check: lint, format, types (Python and the viewer's JS), the JS tests and the
# whole pytest suite (arguments go to pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh --dev
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/mypy
if ! command -v node >/dev/null || [ ! -x node_modules/.bin/tsc ]; then
    echo "test: the JS checks need node and node_modules (scripts/system-deps.sh, setup.sh)" >&2
    exit 1
fi
node_modules/.bin/tsc -p jsconfig.json
# the files, not the folder: Node 21+ takes a folder argument as a file to run
mapfile -t js_tests < <(find web/tests -name '*.test.js' | sort)
[ ${#js_tests[@]} -gt 0 ] || { echo "test: no web/tests/**/*.test.js" >&2; exit 1; }
node --test "${js_tests[@]}"
# the slowest tests, so that a run shows where the suite's time goes (CI aims at 20 minutes)
.venv/bin/pytest --durations=20 "$@"
