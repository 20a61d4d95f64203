#!/usr/bin/env bash
# The Python package's tests (pytest, python/tests) against the ikt binary:
# a Python run equals `ikt run` bit for bit, sweeps write what `ikt sweep`
# writes, errors name the key, Ctrl-C keeps what was measured.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p ikt-launch
. scripts/python-env.sh
# From the repository root, so `import ikt` is the installed package, not ./python/ikt.
IKT="$PWD/target/release/ikt" "$PYVENV/bin/pytest" -q python/tests
