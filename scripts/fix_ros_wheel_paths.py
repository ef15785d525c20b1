"""Rewrite the build machine's paths baked into the ROS 2 wheels' CMake files.

The ros-jazzy-* wheels ship CMake config files that point at
/opt/python/cp311-cp311/include/python3.11 and at that machine's numpy include
directory; CMake refuses them. Point them at this interpreter's headers and
numpy instead (see shared/ROS_ON_PYPI.md). Idempotent.
"""
import glob
import os
import sys
import sysconfig

import numpy

PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main(prefix: str) -> int:
    replacements = {
        NUMPY_INCLUDE: numpy.get_include(),
        PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in glob.glob(os.path.join(prefix, "share", "*", "cmake", "*.cmake")):
        with open(path, encoding="utf-8") as stream:
            text = stream.read()
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            with open(path, "w", encoding="utf-8") as stream:
                stream.write(new)
            changed += 1
    print(f"fix_ros_wheel_paths: {changed} CMake files rewritten under {prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
