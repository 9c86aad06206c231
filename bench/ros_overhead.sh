#!/usr/bin/env bash
# ROS overhead: the same session (seed, settings) through the ROS nodes (roslaunch learn.launch: learner, planner node,
# preference server, synthetic teacher) and through the ROS-free hsbc_session, one after the other; compares wall times and
# checks that both asked and labelled the same queries (ABBA order, see below). Writes bench/results/ros_overhead.md.
#   [COOLDOWN=s] bench/ros_overhead.sh [rounds] [seed]   (default: 51 rounds, seed 1: the README's main job)
# Run it on an otherwise idle machine: both runs use 2 threads.
set -eo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="/usr/bin:$PATH"
ROUNDS="${1:-51}"
SEED="${2:-1}"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
OUT="$(mktemp -d /tmp/hsbc_ros_overhead.XXXXXX)"
cd "$ROOT"
# ABBA order (plain, ros, ros, plain) with a pause before each run (COOLDOWN seconds, default 120): on this VM the
# second of two back-to-back sessions ran 16 % slower than the first, ROS or not (two plain sessions in a row:
# 204.6 s, then 237.9 s); the pause and the order keep that out of the comparison.
export COOLDOWN="${COOLDOWN:-120}"
run_plain() {
  local t0 t1
  sleep "$COOLDOWN"
  t0=$(date +%s.%N)
  "$ROOT/.catkin_ws/devel/lib/hsbc_alignment/hsbc_session" --config config/session.yaml seed="$SEED" rounds="$ROUNDS" \
    output_dir="$OUT/$1" >"$OUT/$1.log" 2>&1
  t1=$(date +%s.%N)
  echo "$t0 $t1" >"$OUT/$1.wall"
}
run_ros() {
  local t0 t1
  sleep "$COOLDOWN"
  t0=$(date +%s.%N)
  roslaunch hsbc_alignment learn.launch seed:="$SEED" rounds:="$ROUNDS" session_dir:="$OUT/$1" >"$OUT/$1.log" 2>&1
  t1=$(date +%s.%N)
  echo "$t0 $t1" >"$OUT/$1.wall"
}
run_plain plain1
run_ros ros1
run_ros ros2
run_plain plain2
/usr/bin/python3 - "$OUT" "$ROUNDS" "$SEED" <<'PY'
import filecmp, json, os, subprocess, sys, time
out, rounds, seed = sys.argv[1], sys.argv[2], sys.argv[3]
def col(d, name):
    rows = [l.rstrip("\n").split(",") for l in open(os.path.join(out, d, "rounds.csv"))]
    i = rows[0].index(name)
    return sum(float(x[i]) for x in rows[1:])
def wall(d):
    t0, t1 = map(float, open(os.path.join(out, d + ".wall")).read().split())
    return t1 - t0
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
sys.path.insert(0, "bench")  # the repository root is the working directory
import machine_info
runs = [("plain1", "hsbc_session (no ROS), 1st"), ("ros1", "roslaunch learn.launch, 2nd"),
        ("ros2", "roslaunch learn.launch, 3rd"), ("plain2", "hsbc_session (no ROS), 4th")]
lines = ["# ROS overhead: learn.launch vs hsbc_session", "",
         "commit %s%s, %s, %s" % (commit, " (with uncommitted changes)" if dirty else "",
                                  time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), machine_info.cpu()), "",
         "Same seed (%s) and settings (config/session.yaml, %s rounds, 2 threads; learn.launch with its default planner "
         "node), run in the order plain, ROS, ROS, plain, %s s pause before each. command: `bench/ros_overhead.sh %s %s`" % (seed, rounds, os.environ.get("COOLDOWN", "120"), rounds, seed), "",
         "| run | process wall s | session wall s (summary.json) | rollouts s | training s | learned return |",
         "|---|---|---|---|---|---|"]
for d, name in runs:
    s = json.load(open(os.path.join(out, d, "summary.json")))
    lines.append("| %s | %.1f | %.1f | %.1f | %.1f | %.2f |" % (name, wall(d), s["wall_seconds"], col(d, "t_rollout"),
                                                          col(d, "t_train"), s["learned_return"]))
plain = (wall("plain1") + wall("plain2")) / 2
ros = (wall("ros1") + wall("ros2")) / 2
same = all(filecmp.cmp(os.path.join(out, "plain1/labels.csv"), os.path.join(out, d, "labels.csv"), shallow=False) for d, _ in runs)
lines += ["", "ROS overhead (mean process wall, ROS vs plain): %+.1f %% (%.1f s vs %.1f s). Same labels in all four "
          "(labels.csv identical): %s." % (100 * (ros / plain - 1), ros, plain, "yes" if same else "NO"), ""]
text = "\n".join(lines)
print(text)
os.makedirs("bench/results", exist_ok=True)
open("bench/results/ros_overhead.md", "w").write(text)
PY
echo "sessions in $OUT"
