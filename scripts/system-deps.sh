#!/usr/bin/env bash
# System packages for headless GL tests: Mesa EGL + llvmpipe, and glslangValidator;
# Debian's chromium, which bench/browser.py and tests/browser drive (playwright);
# PostgreSQL's server (initdb, pg_ctl), which the tests start in a temporary folder
# (tests/postgres.py); and Node.js with npm for the viewer's npm modules, tsc and
# node --test.
# As root with apt-get, install what is missing; otherwise say what is missing.
# Idempotent: when everything is installed it only runs dpkg -s and command -v.
set -euo pipefail

packages=(libegl1 libgl1 libgl1-mesa-dri glslang-tools chromium postgresql)

missing=()
# Node and npm are checked as commands, not Debian packages: a Node.js from elsewhere
# (NodeSource's nodejs carries npm) is fine, and Debian's npm would conflict with it.
command -v node >/dev/null || missing+=(nodejs)
command -v npm >/dev/null || missing+=(npm)

if ! command -v dpkg >/dev/null; then
    echo "system-deps: no dpkg here; GL tests need: ${packages[*]} (or your system's equivalents)" >&2
    [ ${#missing[@]} -eq 0 ] || echo "system-deps: missing ${missing[*]} (Node.js 18 or later)" >&2
    exit 0
fi

for package in "${packages[@]}"; do
    dpkg -s "$package" >/dev/null 2>&1 || missing+=("$package")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "system-deps: installing ${missing[*]}" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
    echo "system-deps: missing ${missing[*]}; GL, glslang, browser and PostgreSQL tests will skip (test.sh needs node)." >&2
    echo "system-deps: install with: sudo apt-get install ${missing[*]}" >&2
fi
