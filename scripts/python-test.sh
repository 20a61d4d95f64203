#!/usr/bin/env bash
# The Python package's tests (pytest, python/tests) against the ikt binary:
# a Python run equals `ikt run` bit for bit, sweeps write what `ikt sweep`
# writes, errors name the key, Ctrl-C keeps what was measured.
set -euo pipefail
cd "$(dirname "$0")/.."
# $IKT: an `ikt` built already (CI passes the one its release tests built:
# building `-p ikt-launch` alone unifies other features and rebuilds it).
if [ -z "${IKT:-}" ]; then
  cargo build --release -q -p ikt-launch
  IKT="$PWD/target/release/ikt"
fi
. scripts/python-env.sh
# From the repository root, so `import ikt` is the installed package, not ./python/ikt.
IKT="$IKT" "$PYVENV/bin/pytest" -q python/tests
