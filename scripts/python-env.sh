# Sourced: a virtual environment (target/py-venv, or $IKT_PY_VENV) with the
# ikt Python package built from ./python (pip runs maturin, which builds the
# extension in release mode into this workspace's target/), pytest,
# matplotlib and dask.distributed (the executor test). Needs PyPI; says SKIPPED (fails under CI=true) without it.
. scripts/skip.sh
PYVENV=${IKT_PY_VENV:-target/py-venv}
if [ ! -x "$PYVENV/bin/python" ]; then
  install /tmp/ikt-venv.log python3 -m venv "$PYVENV" || skip python "python3 cannot make a virtual environment"
fi
install /tmp/ikt-pip-ikt.log "$PYVENV/bin/pip" install -q ./python pytest matplotlib "dask[distributed]" ||
  skip python "the ikt package, pytest, matplotlib or dask.distributed cannot be installed (PyPI)"
