# Sourced by the CI steps that need something from outside the build
# (chromium, node, root, PyPI). `skip STEP REASON`: outside CI a visible
# SKIPPED and success; with CI=true (what .ci/run runs under) a failure that
# says what is missing, so CI never passes a step that did not run.
# `install LOG CMD...`: run an install, show its output if it fails.
skip() {
  if [ "${CI:-}" = true ]; then
    echo "$1: FAILED: $2 (CI=true: a step that cannot run fails)" >&2
    exit 1
  fi
  echo "$1: SKIPPED ($2)"
  exit 0
}

install() {
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then
    echo "install failed: $*" >&2
    tail -n 20 "$log" >&2
    return 1
  fi
}
