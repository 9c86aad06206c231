#!/usr/bin/env bash
# The main job: set everything up, then a complete learning session over the ROS nodes with the synthetic teacher
# (roslaunch hsbc_alignment learn.launch: cartpole, HSBC with gamma 0.3, 20 % false labels, 51 rounds + the final
# evaluation, headless). The session directory defaults to sessions/<UTC time>/ (git-ignored).
#   scripts/run_session.sh [FILE.launch] [name:=value ...] [key=value ...]
# FILE.launch: the package's launch file to run (default learn.launch; e.g. learn_human.launch).
# name:=value are launch arguments (task, method, teacher, gamma, seed, rounds, threads, session_dir, ttl, ...);
# key=value are further session overrides of config/session.yaml (hsbc_session's syntax), e.g.
#   scripts/run_session.sh teacher:=flips:3 gamma:=0.4 seed:=4
#   scripts/run_session.sh method:=bt hsbc.max_steps=200
# Without ROS: .catkin_ws/devel/lib/hsbc_alignment/hsbc_session --config config/session.yaml key=value ...
# When no ROS master answers at $ROS_MASTER_URI, one is started for the session (roscore on that port, its output in
# <session_dir>/roscore.log), started again if it dies, and stopped at the end; the launch's nodes come back by
# themselves when they are killed (learn.launch respawn:=true). HSBC_NO_SETUP=1 skips the set-up (already built).
set -eo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# ROS tools start with "#!/usr/bin/env python3": make that Debian's python3 (which has rospy), not a pyenv one
export PATH="/usr/bin:$PATH"
[ "${HSBC_NO_SETUP:-0}" = 1 ] || "$ROOT/scripts/setup.sh"
launch_args=()
launch_file=learn.launch
overrides=""
have_dir=0
for a in "$@"; do
  case "$a" in
    *:=*) launch_args+=("$a"); [[ "$a" == session_dir:=* ]] && have_dir=1 ;;
    *=*) overrides+="${overrides:+ }$a" ;;
    *.launch) launch_file="$a" ;;
    *) echo "run_session: '$a' is neither name:=value nor key=value (nor a launch file)" >&2; exit 2 ;;
  esac
done
session_dir="$ROOT/sessions/$(date -u +%Y%m%dT%H%M%SZ)"
if [ "$have_dir" -eq 1 ]; then
  for a in "${launch_args[@]}"; do [[ "$a" == session_dir:=* ]] && session_dir="${a#session_dir:=}"; done
else
  launch_args+=("session_dir:=$session_dir")
fi
[ -z "$overrides" ] || launch_args+=("args:=$overrides")
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
# it stays in the caller's directory: the nodes take relative paths (task:=robot.yaml, session_dir:=s1) from there

master_online() { python3 -c 'import rosgraph, sys; sys.exit(0 if rosgraph.is_master_online() else 1)'; }
# roslaunch ends with status 0 also when the learner refused the session (or it was stopped): the session's end is
# a summary.json written by this run (one already there, of an earlier run, does not count)
summary_stamp() { stat -c '%y %s %i' "$session_dir/summary.json" 2>/dev/null || echo none; }
summary_before=$(summary_stamp)
finished() {
  [ "$1" != 0 ] && return "$1"
  [ -f "$session_dir/summary.json" ] && [ "$(summary_stamp)" != "$summary_before" ] && return 0
  echo "[run_session] the session did not finish (no new $session_dir/summary.json): see the learner's message above" \
       "(a session that was stopped goes on with the same arguments and resume:=true)" >&2
  return 1
}
if master_online; then
  set +e
  roslaunch --screen hsbc_alignment "$launch_file" "${launch_args[@]}"
  finished $?
  exit $?
fi
port=$(python3 -c 'import os, urllib.parse; print(urllib.parse.urlparse(os.environ.get("ROS_MASTER_URI", "http://localhost:11311")).port or 11311)')
mkdir -p "$session_dir"
# the master, kept up until the session ends (a master that dies is started again; the nodes keep their connections)
(
  core=""
  trap '[ -z "$core" ] || kill -INT "$core" 2>/dev/null; wait; exit 0' INT TERM
  while true; do
    roscore -p "$port" >>"$session_dir/roscore.log" 2>&1 &
    core=$!
    wait "$core" || true
    echo "[run_session] the ROS master (port $port) ended; starting it again" >&2
    sleep 1
  done
) &
keeper=$!
for _ in $(seq 1 300); do master_online && break; sleep 0.1; done
set +e
roslaunch --screen hsbc_alignment "$launch_file" "${launch_args[@]}"
rc=$?
kill -TERM "$keeper" 2>/dev/null
wait "$keeper" 2>/dev/null
finished "$rc"
exit $?
