#!/usr/bin/env bash
# Run the test suite with the venv's interpreter. pytest's exit code 5 ("no tests collected")
# is an error here: a suite that runs nothing must not pass.
set -uo pipefail
py=${1:-.venv/bin/python}
shift || true
"$py" -m pytest "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "run_tests: pytest collected no tests" >&2
fi
exit "$rc"
