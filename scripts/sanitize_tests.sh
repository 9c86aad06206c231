#!/usr/bin/env bash
# Builds the core's gtest suites with AddressSanitizer and UndefinedBehaviorSanitizer (CMake option HSBC_SANITIZE) in
# a catkin workspace of its own (.catkin_ws_sanitize/, git-ignored; the normal build is untouched) and runs them.
# Any sanitizer report fails the run.
#   scripts/sanitize_tests.sh [units|planning|ros|all] (default units: test_core_units, a minute; planning: the
#                                                      planner, training, closed-loop and checkpoint suites, slow;
#                                                      ros: the ROS unit tests that need no master: message
#                                                      converters, dataset bags, query markers; ci: units and
#                                                      ros, what scripts/run_tests.sh runs)
set -euo pipefail
export PATH="/usr/bin:$PATH"
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WS="$ROOT/.catkin_ws_sanitize"
WHICH="${1:-units}"
case "$WHICH" in
  units) TARGETS=(test_core_units) ;;
  planning) TARGETS=(test_core_planning) ;;
  ros) TARGETS=(test_ros_conversions test_ros_query_markers) ;;
  ci) TARGETS=(test_core_units test_ros_conversions test_ros_query_markers) ;;
  all) TARGETS=(test_core_units test_core_planning test_ros_conversions test_ros_query_markers) ;;
  *) echo "sanitize_tests: unknown suite '$WHICH' (units, planning, ros, ci, all)"; exit 2 ;;
esac
[ -d "$ROOT/.catkin_ws/src/hsbc_alignment" ] || "$ROOT/scripts/setup.sh"   # the packages, and the links below
mkdir -p "$WS/src"
[ -e "$WS/src/hsbc_alignment" ] || ln -s "$ROOT/.catkin_ws/src/hsbc_alignment" "$WS/src/hsbc_alignment"
cd "$WS"
catkin_make -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 \
  -DHSBC_SANITIZE=ON -DCATKIN_ENABLE_TESTING=ON -j"$(nproc)" "${TARGETS[@]}" >"$WS/build.log" 2>&1 ||
  { tail -40 "$WS/build.log"; echo "sanitize_tests: build failed (log: $WS/build.log)"; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
fail=0
for t in "${TARGETS[@]}"; do
  echo "sanitize_tests: $t"
  "$WS/devel/lib/hsbc_alignment/$t" >"$WS/$t.log" 2>&1 || fail=1
  grep -E "^\[  (PASSED|FAILED) |ERROR: (Address|Leak)Sanitizer|runtime error:" "$WS/$t.log" | head -20
done
[ "$fail" -eq 0 ] && echo "sanitize_tests: clean" || { echo "sanitize_tests: FAILED (logs: $WS/*.log)"; exit 1; }
