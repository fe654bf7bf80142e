#!/usr/bin/env bash
# Start the mock3d web service on its embedded defaults: data in ./data, the demo document
# made on first start, http://127.0.0.1:8000 (options: mock3d serve --help).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
exec .venv/bin/mock3d serve "$@"
