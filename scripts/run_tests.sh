#!/usr/bin/env bash
# Sets everything up, then runs every test: the core-dependency check, the gtest suites (no ROS master) and
# any rostest suites, through catkin, then the core's unit tests and the ROS unit tests that need no master built
# with ASan and UBSan (scripts/sanitize_tests.sh ci). Exits non-zero on any failure.
set -uo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# ROS tools start with "#!/usr/bin/env python3": make that Debian's python3 (which has rospy), not a pyenv one
export PATH="/usr/bin:$PATH"
WS="$ROOT/.catkin_ws"
"$ROOT/scripts/setup.sh" || exit 1
# every test's temporary files (sessions, bags, datasets) go to one directory, removed when the run ends
TEST_TMP="$(mktemp -d "${TMPDIR:-/tmp}/hsbc_tests.XXXXXX")" || exit 1
trap 'rm -rf "$TEST_TMP"' EXIT
export TMPDIR="$TEST_TMP" TEST_TMPDIR="$TEST_TMP/"  # TEST_TMPDIR: gtest's TempDir()
fail=0
"$ROOT/scripts/check_core_deps.sh" || fail=1
cd "$WS"
rm -rf "$WS/build/test_results"
catkin_make run_tests -j"$(nproc)" >"$WS/test.log" 2>&1 || true
grep -E "^\[ *(RUN|OK|FAILED|PASSED|  FAILED) *\]|^\[==========\]|tests? (PASSED|FAILED)|Failure|error:" "$WS/test.log" | grep -vE "^\[ RUN" | tail -80
if ! catkin_test_results "$WS/build/test_results" --verbose >"$WS/test_results.txt" 2>&1; then fail=1; fi
tail -5 "$WS/test_results.txt"
# a run that executed no test is a failure too
if ! grep -qE "Summary: [1-9][0-9]* tests" "$WS/test_results.txt"; then echo "run_tests: no test ran"; fail=1; fi
# the core's unit tests again, built with AddressSanitizer and UndefinedBehaviorSanitizer (a workspace of their own)
"$ROOT/scripts/sanitize_tests.sh" ci || fail=1
if [ "$fail" -ne 0 ]; then echo "run_tests: FAILED (log: $WS/test.log)"; exit 1; fi
echo "run_tests: all tests passed"
