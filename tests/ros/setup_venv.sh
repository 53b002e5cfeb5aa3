#!/usr/bin/env bash
# Creates (once) the Python ROS 2 peer used by the harness tests: rclpy + Fast DDS + standard
# messages from the PyPI Kilted wheels, rosbags, and the risk_guidance_msgs interface package
# built from msg/ with plain CMake into the venv. Re-running is cheap: a stamp file records
# the inputs (this script and msg/) and the build is redone only when they change.
# Usage: tests/ros/setup_venv.sh [VENV_DIR]   (default: .ros-venv in the repository)
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV="${1:-${RISK_GUIDANCE_ROS_VENV:-$PWD/.ros-venv}}"
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  for c in python3.11 python3.12; do
    if command -v "$c" >/dev/null 2>&1; then PY="$c"; break; fi
  done
fi
[ -n "$PY" ] || { echo "setup_venv: need python3.11 or python3.12 (the Kilted wheels are cp311/cp312)" >&2; exit 1; }

STAMP_IN="$( (cat "$0"; cat msg/package.xml msg/CMakeLists.txt msg/msg/*.msg msg/action/*.action) | sha256sum | cut -d' ' -f1)"
if [ -f "$VENV/.risk_guidance_stamp" ] && [ "$(cat "$VENV/.risk_guidance_stamp")" = "$STAMP_IN" ]; then
  echo "setup_venv: $VENV is up to date"
  exit 0
fi

echo "setup_venv: creating $VENV with $PY"
"$PY" -m venv "$VENV"
# shellcheck disable=SC1091
. "$VENV/bin/activate"
python -m pip install --quiet --upgrade pip
python -m pip install --quiet \
  'ros-kilted-rclpy[fastrtps]' ros-kilted-std-msgs ros-kilted-geometry-msgs ros-kilted-nav-msgs \
  ros-kilted-rosgraph-msgs ros-kilted-sensor-msgs ros-kilted-diagnostic-msgs ros-kilted-visualization-msgs ros-kilted-action-msgs 'pymavlink==2.4.50' 'pyproj>=3.6,<4' \
  ros-kilted-ament-cmake ros-kilted-ament-cmake-include-directories ros-kilted-ament-cmake-ros-core \
  ros-kilted-ament-package ros-kilted-rosidl-default-generators ros-kilted-rosidl-core-generators \
  catkin_pkg 'cmake>=3.22' 'rosbags==0.11.9' numpy tifffile pyyaml

# The wheels' exported CMake files name the interpreter they were built with; point them at
# this venv's Python headers and numpy.
PYINC="$(python -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
NPINC="$(python -c 'import numpy; print(numpy.get_include())')"
{ grep -rl --include='*.cmake' '/opt/python/cp3' "$VENV/share" 2>/dev/null || true; } | while read -r f; do
  sed -i -E "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${PYINC}#g; \
             s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/(_core|core)/include#${NPINC}#g" "$f"
done

export AMENT_PREFIX_PATH="$VENV"
BUILD="$(mktemp -d)"
trap 'rm -rf "$BUILD"' EXIT
cmake -S msg -B "$BUILD" -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
  -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >"$BUILD/configure.log" 2>&1 \
  || { cat "$BUILD/configure.log" >&2; exit 1; }
cmake --build "$BUILD" -j2 >"$BUILD/build.log" 2>&1 || { tail -50 "$BUILD/build.log" >&2; exit 1; }
cmake --install "$BUILD" >/dev/null
python -c 'import rclpy, risk_guidance_msgs.msg as m, nav_msgs.msg, sensor_msgs.msg, diagnostic_msgs.msg, visualization_msgs.msg, rosbags, pymavlink, pyproj; print("setup_venv: rclpy + risk_guidance_msgs OK:", m.RadarTrackArray.__name__); import risk_guidance_msgs.action'
echo "$STAMP_IN" >"$VENV/.risk_guidance_stamp"
