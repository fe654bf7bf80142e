#!/usr/bin/env bash
# Create .venv (Python 3.11) and install mock3d into it; with --dev also the test tools.
# Install the npm packages of package-lock.json into node_modules/ (the viewer's modules,
# tsc) when node_modules is missing or older than the lock file.
# Idempotent: a second run only checks that everything is installed.
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-python3}
if ! "$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    echo "mock3d needs Python 3.11; '$python' is $("$python" --version 2>&1 || echo missing)" >&2
    exit 1
fi

scripts/system-deps.sh

if [ ! -x .venv/bin/python ]; then
    if ! "$python" -m venv .venv 2>/dev/null; then
        # Debian splits venv out of the interpreter; install it when we can (root + apt).
        rm -rf .venv
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
            apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
        fi
        "$python" -m venv .venv
    fi
fi

extras=""
[ "${1:-}" = "--dev" ] && extras="[dev]"
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e ".${extras}"

stamp=node_modules/.package-lock.json  # npm rewrites it on every install
if [ ! -f "$stamp" ] || [ package-lock.json -nt "$stamp" ]; then
    if command -v npm >/dev/null; then
        npm ci --no-audit --no-fund --loglevel=error >/dev/null
    else
        echo "setup: no npm; /static/vendor will have nothing to serve until npm ci runs" >&2
    fi
fi
