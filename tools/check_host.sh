#!/usr/bin/env bash
# Check the host has what the set-up needs; say what is missing and how to get it.
set -euo pipefail
python=${1:-python3}
fail() { echo "set-up: $*" >&2; exit 1; }
command -v "$python" >/dev/null || fail "'$python' not found: install Python 3.11 (the ROS 2 Jazzy wheels are cp311)"
ver=$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
[ "$ver" = "3.11" ] || fail "'$python' is Python $ver; the ROS 2 Jazzy wheels need 3.11 (run: make PYTHON=python3.11 ...)"
"$python" -c 'import venv' 2>/dev/null || fail "the venv module is missing (Debian: apt-get install python3.11-venv)"
inc=$("$python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
[ -f "$inc/Python.h" ] || fail "Python headers missing ($inc/Python.h); ff_planner_msgs needs them (Debian: apt-get install python3.11-dev)"
for tool in g++ cmake make; do
  command -v "$tool" >/dev/null || fail "'$tool' not found (Debian: apt-get install build-essential cmake)"
done
