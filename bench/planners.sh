#!/usr/bin/env bash
# Planner nodes: the same session (seed, settings, two rollouts requested at a time) through learn.launch with
#   (a) one planner node with 1 MPPI thread, (b) two planner nodes with 1 thread each, (c) one planner node with 2
# threads; compares the planning wall time per round (rounds.csv t_rollout: the rollout stage, query scoring
# excluded) and the final evaluation, and checks that all three asked and labelled the same queries.
# Writes bench/results/planners.md.
#   bench/planners.sh [rounds] [seed]        (default: 15 rounds -- 5 random-policy, 10 MPPI -- seed 1)
# Run it on an otherwise idle machine.
set -eo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="/usr/bin:$PATH"
ROUNDS="${1:-15}"
SEED="${2:-1}"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
OUT="$(mktemp -d /tmp/hsbc_planners.XXXXXX)"
cd "$ROOT"
run() {  # name planners planner_threads
  local t0 t1
  t0=$(date +%s.%N)
  roslaunch hsbc_alignment learn.launch seed:="$SEED" rounds:="$ROUNDS" planners:="$2" planner_threads:="$3" \
    parallel_rollouts:=2 session_dir:="$OUT/$1" >"$OUT/$1.log" 2>&1
  t1=$(date +%s.%N)
  echo "$t0 $t1" >"$OUT/$1.wall"
}
run one_1thread 1 1
run two_1thread 2 1
run one_2threads 1 2
/usr/bin/python3 - "$OUT" "$ROUNDS" "$SEED" <<'PY'
import json, os, subprocess, sys, time, filecmp
out, rounds, seed = sys.argv[1], sys.argv[2], sys.argv[3]
def rows(d):
    r = [l.rstrip("\n").split(",") for l in open(os.path.join(out, d, "rounds.csv"))]
    return [dict(zip(r[0], x)) for x in r[1:]]
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
sys.path.insert(0, "bench")  # the repository root is the working directory
import machine_info
runs = [("one_1thread", "1 planner node, 1 thread"), ("two_1thread", "2 planner nodes, 1 thread each"),
        ("one_2threads", "1 planner node, 2 threads")]
lines = ["# Planner nodes: planning wall time per round", "",
         "commit %s%s, %s, %s" % (commit, " (with uncommitted changes)" if dirty else "",
                                  time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), machine_info.cpu()), "",
         "learn.launch, config/session.yaml, seed %s, %s rounds, parallel_rollouts 2 (two rollouts requested at a time), "
         "planner_threads as below. command: `bench/planners.sh %s %s`" % (seed, rounds, rounds, seed), "",
         "| run | MPPI rounds | planning s per MPPI round (mean) | vs 1 node, 1 thread | all rounds' planning s | final evaluation s | launch wall s | learned return |",
         "|---|---|---|---|---|---|---|---|"]
base = None
for d, name in runs:
    rs = rows(d)
    mppi = [float(r["t_rollout"]) for r in rs if r["random_policy"] == "0"]
    per = sum(mppi) / len(mppi) if mppi else float("nan")
    base = per if base is None else base
    s = json.load(open(os.path.join(out, d, "summary.json")))
    t0, t1 = map(float, open(os.path.join(out, d + ".wall")).read().split())
    final_eval = s["wall_seconds"] - sum(float(r["t_round"]) for r in rs)
    lines.append("| %s | %d | %.2f | %.2fx | %.1f | %.1f | %.1f | %.2f |" % (name, len(mppi), per, per / base,
                 sum(float(r["t_rollout"]) for r in rs), final_eval, t1 - t0, s["learned_return"]))
same = all(filecmp.cmp(os.path.join(out, "one_1thread/labels.csv"), os.path.join(out, d, "labels.csv"), shallow=False) for d, _ in runs)
lines += ["", "Same labels in all three (labels.csv identical): %s." % ("yes" if same else "NO"), ""]
text = "\n".join(lines)
print(text)
os.makedirs("bench/results", exist_ok=True)
open("bench/results/planners.md", "w").write(text)
PY
echo "sessions in $OUT"
