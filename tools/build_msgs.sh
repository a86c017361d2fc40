#!/usr/bin/env bash
# Build the ff_planner_msgs interface package from the ROS 2 wheels and install it into VENV.
#
# usage: tools/build_msgs.sh VENV BUILD_DIR
# With VENV as the install prefix nothing else is needed at run time: the wheels'
# ros_wheels_bootstrapper.pth puts <venv>/lib on the library path.
set -euo pipefail
venv=$(cd "$1" && pwd)
build=$2
src="$(cd "$(dirname "$0")/.." && pwd)/msg_defs/ff_planner_msgs"
export PATH="$venv/bin:$PATH" AMENT_PREFIX_PATH="$venv"
log="$build.log"
mkdir -p "$(dirname "$build")"
if ! { cmake -S "$src" -B "$build" -DCMAKE_INSTALL_PREFIX="$venv" -DCMAKE_PREFIX_PATH="$venv" \
         -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF &&
       cmake --build "$build" -j "$(nproc)" &&
       cmake --install "$build"; } > "$log" 2>&1; then
  tail -n 40 "$log" >&2
  echo "build_msgs: building ff_planner_msgs failed; full log: $log" >&2
  exit 1
fi
"$venv/bin/python" -c 'import ff_planner_msgs.msg' || {
  echo "build_msgs: ff_planner_msgs was installed but does not import from $venv/bin/python" >&2
  exit 1
}
