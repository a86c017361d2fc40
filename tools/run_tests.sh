#!/usr/bin/env bash
# Run the static checks (ruff, mypy; configured in ruff.toml and mypy.ini), then the test suite
# with the venv's interpreter. pytest's exit code 5 ("no tests collected") is an error here:
# a suite that runs nothing must not pass.
set -uo pipefail
py=${1:-.venv/bin/python}
shift || true
bin=$(dirname "$py")
echo "==> ruff check (ruff.toml)"
"$bin/ruff" check ff_planner tools test || { echo "run_tests: ruff found problems (see above)" >&2; exit 1; }
echo "==> mypy (mypy.ini)"
"$bin/mypy" || { echo "run_tests: mypy found problems (see above)" >&2; exit 1; }
if [ "$#" -eq 0 ]; then
  # the whole suite: a collection that lost tests (an import error, a renamed file) must not pass
  min_tests=${FF_PLANNER_MIN_TESTS:-200}
  collected=$("$py" -m pytest --collect-only -q 2>/dev/null | sed -n 's/^\([0-9][0-9]*\) tests\{0,1\} collected.*/\1/p' | tail -n 1)
  if [ -z "$collected" ] || [ "$collected" -lt "$min_tests" ]; then
    echo "run_tests: pytest collected ${collected:-no} tests, at least $min_tests expected" >&2
    exit 1
  fi
  echo "==> pytest ($collected tests)"
else
  echo "==> pytest $*"
fi
# both cores (pytest-xdist), a test file whole on one worker (its module fixtures run once);
# FF_PLANNER_TEST_WORKERS=1 runs the suite in one process
workers=${FF_PLANNER_TEST_WORKERS:-2}
parallel=()
if [ "$workers" -gt 1 ]; then
  parallel=(-n "$workers" --dist loadfile)
fi
"$py" -m pytest "${parallel[@]}" "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "run_tests: pytest collected no tests" >&2
fi
exit "$rc"
