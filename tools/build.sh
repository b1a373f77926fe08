#!/usr/bin/env bash
# colcon build of the workspace against the ROS 2 Jazzy wheels in .venv.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
. .venv/bin/activate
# Without the venv on AMENT_PREFIX_PATH rosidl finds no typesupport
# ("No 'rosidl_typesupport_c' found").
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
echo 'build: colcon build'
colcon --log-base log build --base-paths src --event-handlers console_direct- \
  --cmake-args -DBUILD_TESTING=ON -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" \
  "$@"
touch install/.airgait-build-stamp
