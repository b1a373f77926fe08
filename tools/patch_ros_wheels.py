"""Rewrite the wheel-build machine's include paths in the ROS wheels' CMake exports.

The ``ros-jazzy-*`` wheels ship ``share/**/*.cmake`` files that still name the include
directories of the machine that built them (``/opt/python/cp311-cp311/...``).  rosidl's
Python generator links against those exports, so ``colcon build`` of an interface
package fails unless they point at this venv's Python headers and numpy headers.
Idempotent: files already rewritten are left alone.
"""

import pathlib
import sys
import sysconfig

import numpy

_OLD_PY = '/opt/python/cp311-cp311/include/python3.11'
_OLD_NP = '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'


def main(venv):
    """Patch every CMake file under ``venv/share``; print how many changed."""
    new_py = sysconfig.get_paths()['include']
    new_np = numpy.get_include()
    changed = 0
    for path in pathlib.Path(venv, 'share').rglob('*.cmake'):
        text = path.read_text()
        if _OLD_PY not in text and _OLD_NP not in text:
            continue
        path.write_text(text.replace(_OLD_NP, new_np).replace(_OLD_PY, new_py))
        changed += 1
    print(f'setup: patched include paths in {changed} CMake export file(s)')


if __name__ == '__main__':
    main(sys.argv[1] if len(sys.argv) > 1 else '.venv')
