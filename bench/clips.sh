#!/usr/bin/env bash
# Query clips through the ROS nodes: time from a query being submitted to its clip being ready (Clip.ready -
# Clip.posted, as the clip renderer reports it), for cartpole and walker at the default size (320x240 per view,
# 20 fps, GIF). learn_human.launch with every label simulated and a teacher that waits long enough per batch for
# all ten clips to be rendered (so none is skipped as answered). Writes bench/results/clips.md.
#   bench/clips.sh [rounds] [teacher_delay_s]      (default: 3 rounds, 25 s)
set -eo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="/usr/bin:$PATH"
ROUNDS="${1:-3}"
DELAY="${2:-25}"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
OUT="$(mktemp -d /tmp/hsbc_clips.XXXXXX)"
cd "$ROOT"
for task in cartpole walker; do
  roslaunch hsbc_alignment learn_human.launch task:="$task" rounds:="$ROUNDS" simulated_labels:=100000 \
    teacher_delay:="$DELAY" session_dir:="$OUT/$task" \
    args:="eval_oracle=false task_overrides.eval_length=10 task_overrides.eval_mppi.samples=16" >"$OUT/$task.log" 2>&1 &
  launch=$!
  /usr/bin/python3 - "$OUT/$task.csv" "$ROUNDS" <<'PY'
import sys, rospy
from hsbc_alignment.msg import Clip, LearningStatus
out, rounds = sys.argv[1], int(sys.argv[2])
rows, state = [], {}
rospy.init_node("clip_bench", anonymous=True)
rospy.Subscriber("/clip_renderer/clips", Clip, lambda m: rows.append((m.query_id, m.round, (m.ready - m.posted).to_sec(), m.render_seconds, m.frames)))
rospy.Subscriber("/learner/status", LearningStatus, lambda m: state.update(s=m.state))
while not rospy.is_shutdown() and state.get("s") not in ("done", "failed"):
    rospy.sleep(0.2)
with open(out, "w") as f:
    f.write("query_id,round,latency_s,render_s,frames\n")
    for r in rows:
        f.write("%d,%d,%.4f,%.4f,%d\n" % r)
PY
  wait "$launch" || true
done
/usr/bin/python3 - "$OUT" "$ROUNDS" "$DELAY" <<'PY'
import os, subprocess, sys, time
out, rounds, delay = sys.argv[1], sys.argv[2], sys.argv[3]
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
sys.path.insert(0, "bench")  # the repository root is the working directory
import machine_info
lines = ["# Query clips through the ROS nodes: submitted to ready", "",
         "commit %s%s, %s, %s" % (commit, " (with uncommitted changes)" if dirty else "",
                                  time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), machine_info.cpu()), "",
         "learn_human.launch, every label simulated, teacher delay %s s per batch, %s rounds, GIF, 320x240 per view, 20 fps. "
         "command: `bench/clips.sh %s %s`. Queries come in batches of 10; the renderer works through a batch one clip "
         "after the other, so the n-th clip of a batch waits for the n-1 before it." % (delay, rounds, rounds, delay), "",
         "| task | clips | render + encode s per clip (mean) | first clip of a batch ready after s (mean) | last clip of a batch ready after s (mean) | all clips: mean / max s |",
         "|---|---|---|---|---|---|"]
for task in ("cartpole", "walker"):
    rows = [l.strip().split(",") for l in open(os.path.join(out, task + ".csv"))][1:]
    if not rows:
        lines.append("| %s | 0 | - | - | - | - |" % task)
        continue
    lat = [float(r[2]) for r in rows]
    ren = [float(r[3]) for r in rows]
    by_round = {}
    for r in rows:
        by_round.setdefault(int(r[1]), []).append(float(r[2]))
    first = [min(v) for v in by_round.values()]
    last = [max(v) for v in by_round.values()]
    lines.append("| %s | %d | %.2f | %.2f | %.2f | %.2f / %.2f |" % (task, len(rows), sum(ren) / len(ren), sum(first) / len(first),
                                                                  sum(last) / len(last), sum(lat) / len(lat), max(lat)))
text = "\n".join(lines) + "\n"
print(text)
open("bench/results/clips.md", "w").write(text)
PY
echo "sessions in $OUT"
