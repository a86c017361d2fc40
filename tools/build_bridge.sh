#!/usr/bin/env bash
# Build the Pinocchio -> CasADi bridge executable against the pip `pin` and `casadi` wheels.
#
# usage: tools/build_bridge.sh VENV OUTPUT
# The wheels ship Pinocchio's C++ CasADi autodiff headers, CasADi's headers and libcasadi.so;
# the compile definitions are the ones Pinocchio's exported CMake config sets
# (cmeel.prefix/lib/cmake/pinocchio/pinocchioTargets.cmake). One build serves every URDF.
set -euo pipefail
venv=$1
output=$2
src="$(cd "$(dirname "$0")/.." && pwd)/ff_planner/model/bridge.cpp"
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
cmeel="$site/cmeel.prefix"
casadi_dir="$site/casadi"
for f in "$cmeel/include/pinocchio/autodiff/casadi.hpp" "$casadi_dir/include/casadi/casadi.hpp" \
         "$cmeel/include/eigen3/Eigen/Core" "$cmeel/include/urdfdom_headers/urdf_model/model.h" \
         "$casadi_dir/libcasadi.so" "$cmeel/lib/libpinocchio_parsers.so"; do
  if [ ! -e "$f" ]; then
    echo "build_bridge: missing $f (is the venv's pin/casadi/cmeel-eigen/cmeel-urdfdom-headers installed?)" >&2
    exit 1
  fi
done
mkdir -p "$(dirname "$output")"
tmp="$output.tmp.$$"
# -O0: the binary runs once per URDF (0.07 s for the bundled chasers even unoptimised), and
# -O1 took 3.5 min instead of 2.5 min to compile on 2 cores.
( start=$SECONDS; while sleep 30; do echo "    ... still compiling the bridge ($((SECONDS - start)) s)"; done ) &
ticker=$!
trap 'kill $ticker 2>/dev/null || true' EXIT
${CXX:-g++} -std=c++17 -O0 -DNDEBUG \
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
  -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 \
  -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0 \
  -I"$cmeel/include" -I"$cmeel/include/eigen3" -I"$cmeel/include/urdfdom_headers" \
  -I"$casadi_dir/include" \
  "$src" -o "$tmp" \
  -L"$cmeel/lib" -L"$casadi_dir" \
  -lpinocchio_parsers -lpinocchio_default -lurdfdom_model -lcasadi \
  -Wl,-rpath,"$cmeel/lib" -Wl,-rpath,"$casadi_dir"
mv "$tmp" "$output"
"$output" --version >/dev/null
