#!/usr/bin/env bash
# The core library must stay ROS-free: no core source may include a ROS header, and the built core library
# may link no ROS library. Exits non-zero naming the offender.
set -uo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
fail=0
hits=$(grep -rnE '#include *[<"](ros/|ros\.h|actionlib|tf2|tf/|rosbag|roscpp|rospy|message_filters|pluginlib|nodelet|[a-z_]+_msgs/|[a-z_]+_srvs/)' \
  "$ROOT/src/core" "$ROOT/include/hsbc_alignment/core" 2>/dev/null)
if [ -n "$hits" ]; then echo "check_core_deps: ROS header in the core:"; echo "$hits"; fail=1; fi
lib=$(find "$ROOT/.catkin_ws/devel/lib" -maxdepth 1 -name 'libhsbc_core.so*' 2>/dev/null | head -1)
if [ -z "$lib" ]; then echo "check_core_deps: libhsbc_core.so not built"; fail=1
else
  bad=$(ldd "$lib" | grep -E 'libros|libroscpp|librosconsole|libxmlrpcpp|libactionlib|libtf2|librostime|libcpp_common|libyaml-cpp' || true)
  if [ -n "$bad" ]; then echo "check_core_deps: the core links ROS (or non-core) libraries:"; echo "$bad"; fail=1; fi
  deps=$(ldd "$lib" | awk '{print $1}' | tr '\n' ' ')
  [ "$fail" -eq 0 ] && echo "check_core_deps: core is ROS-free (links: $deps)"
fi
exit $fail
