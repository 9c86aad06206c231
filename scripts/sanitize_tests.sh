#!/usr/bin/env bash
# Builds test suites (and for `nodes` every node) with AddressSanitizer and UndefinedBehaviorSanitizer (CMake option
# HSBC_SANITIZE) in a catkin workspace of its own (.catkin_ws_sanitize/, git-ignored; the normal build is untouched)
# and runs them. Any sanitizer report fails the run; test/sanitizer/lsan.supp names the libraries' own leaks.
#   scripts/sanitize_tests.sh [units|planning|ros|ci|nodes|all]
#     units     test_core_units (a minute)
#     planning  test_core_planning: the planner, training, closed-loop and checkpoint suites, half an hour; all but
#               ClosedLoop.LearnedRewardBeatsTheRandomPolicy, a 30-round learning run (6 minutes normally, hours
#               under the sanitizers) of the code that the other ClosedLoop tests run
#     ros       the ROS unit tests that need no master: message converters, dataset bags, query markers
#     ci        units and ros: what scripts/run_tests.sh runs
#     nodes     every node built with the sanitizers, then the rostests over them (all but rviz_panel.test: rviz
#               itself is not built with ASan, so it cannot load a sanitized plugin). A report of any node, also
#               one that respawn_node.py would restart, is written under .catkin_ws_sanitize/reports/ and fails
#               the run.
#     all       all of the above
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
  nodes) TARGETS=() ;;
  all) TARGETS=(test_core_units test_core_planning test_ros_conversions test_ros_query_markers) ;;
  *) echo "sanitize_tests: unknown suite '$WHICH' (units, planning, ros, ci, nodes, all)"; exit 2 ;;
esac
ROSTESTS=()
if [ "$WHICH" = nodes ] || [ "$WHICH" = all ]; then
  for f in "$ROOT"/test/ros/*.test; do
    [ "$(basename "$f")" = rviz_panel.test ] || ROSTESTS+=("$(basename "$f")")
  done
fi
BUILD=("${TARGETS[@]}")
[ "${#ROSTESTS[@]}" -eq 0 ] || BUILD+=(all tests)
[ -d "$ROOT/.catkin_ws/src/hsbc_alignment" ] || "$ROOT/scripts/setup.sh"   # the packages, and the links below
mkdir -p "$WS/src"
[ -e "$WS/src/hsbc_alignment" ] || ln -s "$ROOT/.catkin_ws/src/hsbc_alignment" "$WS/src/hsbc_alignment"
cd "$WS"
catkin_make -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 \
  -DHSBC_SANITIZE=ON -DCATKIN_ENABLE_TESTING=ON -j"$(nproc)" "${BUILD[@]}" >"$WS/build.log" 2>&1 ||
  { tail -40 "$WS/build.log"; echo "sanitize_tests: build failed (log: $WS/build.log)"; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$ROOT/test/sanitizer/lsan.supp:print_suppressions=0"  # libraries' own leaks, each named there
fail=0
for t in "${TARGETS[@]}"; do
  echo "sanitize_tests: $t"
  filter="*"
  [ "$t" = test_core_planning ] && filter="-ClosedLoop.LearnedRewardBeatsTheRandomPolicy"
  "$WS/devel/lib/hsbc_alignment/$t" --gtest_filter="$filter" >"$WS/$t.log" 2>&1 || fail=1
  grep -E "^\[  (PASSED|FAILED) |ERROR: (Address|Leak)Sanitizer|runtime error:" "$WS/$t.log" | head -20 || true
done
if [ "${#ROSTESTS[@]}" -gt 0 ]; then
  # nodes report into files (a node's output goes to roslaunch's logs, and a restarted node's report would be lost)
  REPORTS="$WS/reports"
  rm -rf "$REPORTS"; mkdir -p "$REPORTS/new"
  export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:log_path=$REPORTS/new/asan"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:log_path=$REPORTS/new/ubsan"
  export ROS_LOG_DIR="$WS/ros_log"
  unset ROS_MASTER_URI
  set +u; source "$WS/devel/setup.bash"; set -u
  for t in "${ROSTESTS[@]}"; do
    echo "sanitize_tests: rostest $t"
    rostest hsbc_alignment "$t" >"$WS/rostest_$t.log" 2>&1 || { fail=1; echo "  failed (log: $WS/rostest_$t.log)"; }
    grep -aE "RESULT:|TESTS:|ERRORS:|FAILURES:" "$WS/rostest_$t.log" | tr -d '\033' | sed 's/\[[0-9;]*m//g' | tr '\n' ' ' || true; echo
    if [ -n "$(ls -A "$REPORTS/new")" ]; then
      fail=1; mv "$REPORTS/new" "$REPORTS/$t"; mkdir -p "$REPORTS/new"
      for r in "$REPORTS/$t"/*; do echo "  sanitizer report $r:"; head -30 "$r"; done
    fi
  done
fi
[ "$fail" -eq 0 ] && echo "sanitize_tests: clean" || { echo "sanitize_tests: FAILED (logs: $WS/*.log)"; exit 1; }
