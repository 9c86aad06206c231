#!/usr/bin/env bash
# The main job: set everything up, then a complete learning session over the ROS nodes with the synthetic teacher
# (roslaunch hsbc_alignment learn.launch: cartpole, HSBC with gamma 0.3, 20 % false labels, 51 rounds + the final
# evaluation, headless). The session directory defaults to sessions/<UTC time>/ (git-ignored).
#   scripts/run_session.sh [name:=value ...] [key=value ...]
# name:=value are launch arguments (task, method, teacher, gamma, seed, rounds, threads, session_dir, ttl, ...);
# key=value are further session overrides of config/session.yaml (hsbc_session's syntax), e.g.
#   scripts/run_session.sh teacher:=flips:3 gamma:=0.4 seed:=4
#   scripts/run_session.sh method:=bt hsbc.max_steps=200
# Without ROS: .catkin_ws/devel/lib/hsbc_alignment/hsbc_session --config config/session.yaml key=value ...
set -eo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# ROS tools start with "#!/usr/bin/env python3": make that Debian's python3 (which has rospy), not a pyenv one
export PATH="/usr/bin:$PATH"
"$ROOT/scripts/setup.sh"
launch_args=()
overrides=""
have_dir=0
for a in "$@"; do
  case "$a" in
    *:=*) launch_args+=("$a"); [[ "$a" == session_dir:=* ]] && have_dir=1 ;;
    *=*) overrides+="${overrides:+ }$a" ;;
    *) echo "run_session: '$a' is neither name:=value nor key=value" >&2; exit 2 ;;
  esac
done
[ "$have_dir" -eq 1 ] || launch_args+=("session_dir:=$ROOT/sessions/$(date -u +%Y%m%dT%H%M%SZ)")
[ -z "$overrides" ] || launch_args+=("args:=$overrides")
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
cd "$ROOT"
exec roslaunch --screen hsbc_alignment learn.launch "${launch_args[@]}"
