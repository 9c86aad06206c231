#!/usr/bin/env bash
# ROS overhead: the same session (seed, settings) through the ROS nodes (roslaunch learn.launch: learner, planner node,
# preference server, synthetic teacher) and through the ROS-free hsbc_session, one after the other; compares wall times and
# checks that both asked and labelled the same queries. Writes bench/results/ros_overhead.md.
#   bench/ros_overhead.sh [rounds] [seed]          (default: 51 rounds, seed 1: the README's main job)
# Run it on an otherwise idle machine: both runs use 2 threads.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="/usr/bin:$PATH"
ROUNDS="${1:-51}"
SEED="${2:-1}"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
OUT="$(mktemp -d /tmp/hsbc_ros_overhead.XXXXXX)"
cd "$ROOT"
t0=$(date +%s.%N)
"$ROOT/.catkin_ws/devel/lib/hsbc_alignment/hsbc_session" --config config/session.yaml seed="$SEED" rounds="$ROUNDS" \
  output_dir="$OUT/plain" >"$OUT/plain.log" 2>&1
t1=$(date +%s.%N)
roslaunch hsbc_alignment learn.launch seed:="$SEED" rounds:="$ROUNDS" session_dir:="$OUT/ros" >"$OUT/ros.log" 2>&1
t2=$(date +%s.%N)
same=no
cmp -s "$OUT/plain/labels.csv" "$OUT/ros/labels.csv" && same=yes
/usr/bin/python3 - "$OUT" "$t0" "$t1" "$t2" "$same" "$ROUNDS" "$SEED" <<'PY'
import json, os, subprocess, sys, time
out, t0, t1, t2, same, rounds, seed = sys.argv[1], *map(float, sys.argv[2:5]), sys.argv[5], sys.argv[6], sys.argv[7]
p = json.load(open(os.path.join(out, "plain/summary.json")))
r = json.load(open(os.path.join(out, "ros/summary.json")))
def col(path, name):
    rows = [l.rstrip("\n").split(",") for l in open(path)]
    i = rows[0].index(name)
    return sum(float(x[i]) for x in rows[1:])
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
cpu = [l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")]
plain_wall, ros_wall = t1 - t0, t2 - t1
lines = ["# ROS overhead: learn.launch vs hsbc_session", "",
         "commit %s%s, %s, %s, %d hardware threads" % (commit, " (with uncommitted changes)" if dirty else "",
                                                       time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), cpu[0] if cpu else "?", len(cpu)), "",
         "Same seed (%s) and settings (config/session.yaml, %s rounds, 2 threads). command: `bench/ros_overhead.sh %s %s`" % (seed, rounds, rounds, seed), "",
         "| run | process wall s | session wall s (summary.json) | sum of round times s | training s | learned return |",
         "|---|---|---|---|---|---|"]
for name, w, s, d in (("hsbc_session (no ROS)", plain_wall, p, "plain"), ("roslaunch learn.launch", ros_wall, r, "ros")):
    lines.append("| %s | %.1f | %.1f | %.1f | %.1f | %.2f |" % (name, w, s["wall_seconds"], col(os.path.join(out, d, "rounds.csv"), "t_round"),
                                                           col(os.path.join(out, d, "rounds.csv"), "t_train"), s["learned_return"]))
lines += ["", "ROS overhead (process wall): %+.1f %%. Same labels in both (labels.csv identical): %s." % (100 * (ros_wall / plain_wall - 1), same), ""]
text = "\n".join(lines)
print(text)
os.makedirs("bench/results", exist_ok=True)
open("bench/results/ros_overhead.md", "w").write(text)
PY
echo "sessions in $OUT"
