#!/usr/bin/env bash
# The default regression: lint every RTL module, then the whole pytest suite (Python, golden
# model, cocotb on Verilator and Icarus). Long runs stay behind EFGCN_LONG=1 (see README).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
cd "$here"
py="$here/.venv/bin/python"
[ -x "$py" ] || { echo "run scripts/setup.sh first" >&2; exit 1; }
PYTHON="$py" bash scripts/lint.sh
markers="not slow"                       # also pyproject's addopts: a bare pytest agrees
timeout=900                              # per test, seconds (pyproject: pytest-timeout)
if [ "${EFGCN_LONG:-0}" = 1 ]; then markers="slow or not slow"; timeout=7200; fi
timeout="${EFGCN_TEST_TIMEOUT:-$timeout}"
# worksteal: an idle worker takes tests queued on the other (long simulations end the run)
"$py" -m pytest -q -n "${EFGCN_JOBS:-2}" --dist worksteal --durations=25 --timeout="$timeout" -m "$markers" "$@"
