#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine: Debian packages (ROS 1 from Debian, MuJoCo 2.2, Eigen,
# yaml-cpp, gtest), a catkin workspace in .catkin_ws/ (git-ignored) and a Release build with /usr/bin/python3.
# Idempotent: a second run only rebuilds what changed.
# The workspace's src/hsbc_alignment is a folder of links to the repository's top-level entries, all but
# .catkin_ws itself, so that rosrun, rospack and catkin, walking the package, see one package and no loop.
set -euo pipefail
# ROS tools and CMake helpers (ament, via pluginlib) must find Debian's python3, not a pyenv shim
export PATH="/usr/bin:$PATH"
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WS="$ROOT/.catkin_ws"

PACKAGES=(
  build-essential cmake git pkg-config
  catkin ros-core-dev ros-message-generation ros-std-msgs ros-std-srvs python3-std-srvs python3-rospy python3-rostest librostest-dev
  python3-roslaunch rosbash python3-matplotlib python3-nose
  libactionlib-dev ros-actionlib-msgs libactionlib-msgs-dev python3-actionlib-msgs
  libtf2-ros-dev libsensor-msgs-dev ros-sensor-msgs python3-sensor-msgs libgeometry-msgs-dev ros-geometry-msgs
  python3-geometry-msgs libvisualization-msgs-dev ros-visualization-msgs python3-visualization-msgs
  librosbag-storage-dev python3-rosbag
  libmujoco-dev libqhull-dev libmujoco-samples libosmesa6-dev ffmpeg
  rviz librviz-dev xvfb x11-apps xdotool imagemagick
  libeigen3-dev libyaml-cpp-dev libmuparser-dev libgtest-dev googletest
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

PKG="$WS/src/hsbc_alignment"
mkdir -p "$WS/src"
[ ! -L "$PKG" ] || rm "$PKG"  # the earlier layout: one link back to the repository root, a loop for find -L
mkdir -p "$PKG"
for entry in "$PKG"/* "$PKG"/.[!.]*; do  # links to entries that are gone
  [ -L "$entry" ] && [ ! -e "$entry" ] && rm "$entry"
done
for entry in "$ROOT"/* "$ROOT"/.[!.]*; do
  name="$(basename "$entry")"
  case "$name" in .catkin_ws | .catkin_ws_sanitize | .git | sessions) continue ;; esac
  [ -e "$entry" ] || continue
  [ "$(readlink "$PKG/$name" 2>/dev/null)" = "$entry" ] || ln -sfn "$entry" "$PKG/$name"
done
cd "$WS"
NATIVE="${HSBC_NATIVE:-ON}"
catkin_make -DCMAKE_BUILD_TYPE=Release -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 -DHSBC_NATIVE="$NATIVE" -DCATKIN_ENABLE_TESTING=ON \
  -j"$(nproc)" "$@" >"$WS/build.log" 2>&1 || { tail -60 "$WS/build.log"; echo "setup: build failed (full log: $WS/build.log)"; exit 1; }
echo "setup: built in $WS (log: $WS/build.log)"
