#!/usr/bin/env bash
# Start mock3d on its embedded defaults: a local data folder (./data) and the demo document.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
exec .venv/bin/mock3d start "$@"
