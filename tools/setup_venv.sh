#!/usr/bin/env bash
# Create .venv (Python 3.11) and install requirements.txt into it, then make the ROS
# wheels' CMake exports point at this venv.  Idempotent: make only calls it when
# requirements.txt is newer than the stamp.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
PYTHON=${PYTHON:-python3.11}

if ! command -v "$PYTHON" >/dev/null 2>&1; then
  echo "setup: $PYTHON not found; install Python 3.11 (the ROS 2 Jazzy wheels are cp311)" >&2
  exit 1
fi
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV with $($PYTHON --version)"
  "$PYTHON" -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
  echo "setup: $VENV is not Python 3.11; remove it (rm -rf $VENV) and run make again" >&2
  exit 1
fi
# Always the venv's own pip, never a bare `pip` that could fall through to the system.
echo 'setup: installing requirements.txt into .venv'
"$VENV/bin/python" -m pip install --disable-pip-version-check -q -r requirements.txt 2>&1 \
  | grep -v "is ignored: it is neither a file nor a directory" || true
"$VENV/bin/python" -m pip check >/dev/null 2>&1 || "$VENV/bin/python" -m pip check || true
"$VENV/bin/python" tools/patch_ros_wheels.py "$VENV"
touch "$VENV/.airgait-deps-stamp"
