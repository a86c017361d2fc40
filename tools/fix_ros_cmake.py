"""Point the ROS 2 wheels' exported CMake files at this interpreter.

The ros-jazzy-* wheels were built in a manylinux container; their exported CMake files
(``<venv>/share/*/cmake/*.cmake``) name that container's Python and numpy include
directories, and CMake refuses imported targets whose include paths do not exist. This
rewrites those two paths to the ones of the interpreter running this script. Idempotent.

usage: python tools/fix_ros_cmake.py VENV
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_PYTHON = "/opt/python/cp311-cp311/include/python3.11"
BUILD_NUMPY = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main(venv: str) -> int:
    replacements = {
        BUILD_PYTHON: sysconfig.get_paths()["include"],
        BUILD_NUMPY: numpy.get_include(),
    }
    for target in replacements.values():
        if not Path(target).is_dir():
            print(f"fix_ros_cmake: include directory {target} does not exist", file=sys.stderr)
            return 1
    changed = 0
    for path in sorted(Path(venv, "share").glob("*/cmake/*.cmake")):
        text = path.read_text()
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            changed += 1
    print(f"fix_ros_cmake: rewrote include paths in {changed} CMake files")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
