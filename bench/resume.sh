#!/usr/bin/env bash
# Resume after round K of the default session (config/session.yaml; K = 40 by default). Runs the session
# uninterrupted, then the same session stopped after round K (hsbc_session stop_after=K: no final evaluation, as if
# killed there) and resumed from its checkpoint (resume=true). Times the resume (process start to the session
# restored, as hsbc_session prints it, and the whole resumed process: the rounds left and the final evaluation) and
# compares the resumed session's files with the uninterrupted one's: ensemble.txt, labels.csv, rounds.csv but its
# timing columns, summary.json but wall_seconds. Writes bench/results/resume.md.
#   bench/resume.sh [K] [SEED]
set -euo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
K="${1:-40}"
SEED="${2:-1}"
EXE="$ROOT/.catkin_ws/devel/lib/hsbc_alignment/hsbc_session"
[ -x "$EXE" ] || { echo "resume.sh: $EXE not built; run scripts/setup.sh first"; exit 1; }
OUT="$(mktemp -d /tmp/hsbc_resume.XXXXXX)"
cd "$ROOT"
run() {  # name, args...
  local name="$1" t0 t1
  shift
  t0=$(date +%s.%N)
  "$EXE" --config config/session.yaml threads=2 seed="$SEED" output_dir="$OUT/$name" "$@" >>"$OUT/$name.log" 2>&1
  t1=$(date +%s.%N)
  echo "$t0 $t1" >"$OUT/$name.$#.wall"
  cp "$OUT/$name.$#.wall" "$OUT/$name.last.wall"
}
run full
run resumed stop_after="$K"
cp "$OUT/resumed/checkpoint.bin" "$OUT/checkpoint_round$K.bin"
run resumed resume=true
/usr/bin/python3 - "$OUT" "$K" "$SEED" <<'PY'
import json, os, re, subprocess, sys, time
out, k, seed = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def read(d, f):
    return open(os.path.join(out, d, f)).read()
def untimed(d):
    rows = [l.split(",") for l in read(d, "rounds.csv").splitlines()]
    return [r[:19] + r[24:] for r in rows]
def summary(d):
    s = json.loads(read(d, "summary.json"))
    s.pop("wall_seconds")
    return s
def wall(name):
    t0, t1 = map(float, open(os.path.join(out, name)).read().split())
    return t1 - t0
log = open(os.path.join(out, "resumed.log")).read()
m = re.search(r"resumed from .* after round (\d+) \((\d+) labels\) in ([0-9.]+)s", log)
restore_s = float(m.group(3)) if m else float("nan")
rows = [l.split(",") for l in read("full", "rounds.csv").splitlines()]
i = rows[0].index("t_round")
rerun_s = sum(float(r[i]) for r in rows[1:k + 1])
checks = [("ensemble.txt", read("full", "ensemble.txt") == read("resumed", "ensemble.txt")),
          ("labels.csv", read("full", "labels.csv") == read("resumed", "labels.csv")),
          ("rounds.csv (timing columns t_rollout .. t_round left out)", untimed("full") == untimed("resumed")),
          ("summary.json (wall_seconds left out)", summary("full") == summary("resumed"))]
same = all(ok for _, ok in checks)
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
sys.path.insert(0, "bench")
import machine_info
sj = json.loads(read("full", "summary.json")), json.loads(read("resumed", "summary.json"))
lines = ["# Resume after round %d of the default session" % k, "",
         "commit %s%s, %s, %s" % (commit, " (with uncommitted changes)" if dirty else "",
                                  time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), machine_info.cpu()), "",
         "command: `bench/resume.sh %d %s`: `hsbc_session --config config/session.yaml threads=2 seed=%s` "
         "uninterrupted, then `stop_after=%d` (stops after round %d without the final evaluation, as if killed) and "
         "`resume=true` in the same output_dir." % (k, seed, seed, k, k), "",
         "| | seconds |", "|---|---|",
         "| resume: process start to the session restored from the checkpoint (hsbc_session's `resumed ... in`) | %.3f |" % restore_s,
         "| before checkpoints: the %d rounds run again (their t_round in the uninterrupted run) | %.1f |" % (k, rerun_s),
         "| the resumed process, start to end (rounds %d-%d and the final evaluation) | %.1f |" % (k + 1, len(rows) - 1, wall("resumed.last.wall")),
         "| the uninterrupted process | %.1f |" % wall("full.last.wall"),
         "| wall_seconds in summary.json: uninterrupted / resumed (every round, before and after the stop) | %.1f / %.1f |" % (sj[0]["wall_seconds"], sj[1]["wall_seconds"]),
         "", "checkpoint after round %d: %.2f MB" % (k, os.path.getsize(os.path.join(out, "checkpoint_round%d.bin" % k)) / 1e6), "",
         "The resumed session's files against the uninterrupted one's:", ""]
lines += ["- %s: %s" % (n, "identical" if ok else "DIFFERENT") for n, ok in checks]
lines += ["", "Identical: %s." % ("yes" if same else "NO"), ""]
text = "\n".join(lines)
print(text)
os.makedirs("bench/results", exist_ok=True)
open("bench/results/resume.md", "w").write(text)
PY
echo "sessions in $OUT"
