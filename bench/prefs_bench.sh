#!/usr/bin/env bash
# Preference server throughput and durability: answers/s from one client on loopback with every answer written
# before it is acknowledged (and with fdatasync), then the server is killed with SIGKILL under that load and what
# was acknowledged is counted against what is on disk; then 4 and 16 clients answer and poll at once for SECONDS
# (default 10) beside a submitter, and every acknowledged answer is looked up on disk. Writes
# bench/results/preference_server.md.
#   bench/prefs_bench.sh [count] [seconds]        (default 5000 answers, 10 s per load run)
set -eo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="/usr/bin:$PATH"
COUNT="${1:-5000}"
SECONDS_LOAD="${2:-10}"
[ "${HSBC_NO_SETUP:-0}" = 1 ] || "$ROOT/scripts/setup.sh"  # HSBC_NO_SETUP=1: the build exists
# shellcheck disable=SC1091
source "$ROOT/.catkin_ws/devel/setup.bash"
BIN="$ROOT/.catkin_ws/devel/lib/hsbc_alignment"
OUT="$(mktemp -d /tmp/hsbc_prefs_bench.XXXXXX)"
export ROS_MASTER_URI="http://localhost:$((20000 + RANDOM % 10000))"
roscore -p "${ROS_MASTER_URI##*:}" >"$OUT/roscore.log" 2>&1 &
CORE=$!
trap 'kill $CORE 2>/dev/null; wait 2>/dev/null' EXIT
sleep 3
run_server() {  # dataset sync
  "$BIN/preference_server" _dataset:="$1" _sync:="$2" >"$OUT/server_$(basename "$1").log" 2>&1 &
  echo $!
}
S=$(run_server "$OUT/plain.log" false)
R1=$("$BIN/hsbc_bench_prefs" count="$COUNT" | tail -1)
kill $S; wait $S 2>/dev/null || true
S=$(run_server "$OUT/sync.log" true)
R2=$("$BIN/hsbc_bench_prefs" count="$COUNT" | tail -1)
kill $S; wait $S 2>/dev/null || true
# killed under load
S=$(run_server "$OUT/killed.log" false)
"$BIN/hsbc_bench_prefs" count="$COUNT" ack_file="$OUT/acked.txt" >"$OUT/killed_client.log" 2>&1 &
C=$!
for _ in $(seq 600); do [ -s "$OUT/acked.txt" ] && break; sleep 0.1; done
sleep 0.5  # well inside the answering phase (COUNT answers take several seconds)
kill -9 $S
wait $C 2>/dev/null || true
ACKED=$(wc -l <"$OUT/acked.txt")
ONDISK=$(grep -c '^A ' "$OUT/killed.log" || true)
LOST=$(comm -23 <(sort -n "$OUT/acked.txt" | sort) <(awk '$1=="A"{print $2}' "$OUT/killed.log" | sort))
NLOST=$(printf "%s" "$LOST" | grep -c . || true)
# several clients at once
LOAD_ROWS=""
for N in 4 16; do
  S=$(run_server "$OUT/load$N.log" false)
  R=$("$BIN/hsbc_bench_prefs" clients="$N" seconds="$SECONDS_LOAD" ack_file="$OUT/acked$N.txt" | tail -1) || R="$R (the client reported an error)"
  kill -INT $S; wait $S 2>/dev/null || true
  ACK=$(sort -u "$OUT/acked$N.txt" | wc -l)
  DISK=$(awk '$1=="A"{print $2}' "$OUT/load$N.log" | sort | uniq -c | awk '$1==1' | wc -l)
  DUP=$(awk '$1=="A"{print $2}' "$OUT/load$N.log" | sort | uniq -d | wc -l)
  MISS=$(comm -23 <(sort -u "$OUT/acked$N.txt") <(awk '$1=="A"{print $2}' "$OUT/load$N.log" | sort -u) | wc -l)
  LOAD_ROWS+="| $N clients answering and polling \`~pending\` at once for $SECONDS_LOAD s | $R; on disk: $DISK answers, $MISS acknowledged but missing, $DUP answered twice |"$'\n'
done
{
  echo "# Preference server: throughput and durability"
  echo
  echo "commit $(git -C "$ROOT" rev-parse --short HEAD), $(date -u +%Y-%m-%dT%H:%MZ), $(/usr/bin/python3 "$ROOT/bench/machine_info.py")"
  echo
  echo "One client on loopback, one service call per answer (persistent connection), cartpole-sized queries; then several clients at once (each its own connection, a pending query of its own seeded choice, then a second answer to it, which must be refused). command: \`bench/prefs_bench.sh $COUNT $SECONDS_LOAD\`"
  echo
  echo "| setting | result |"
  echo "|---|---|"
  echo "| every answer written (write(2)) before it is acknowledged | $R1 |"
  echo "| every answer also fdatasync'ed (\`sync:=true\`) | $R2 |"
  echo "| server killed with SIGKILL under load | $ACKED answers acknowledged, $ONDISK on disk, $NLOST acknowledged but missing |"
  printf "%s" "$LOAD_ROWS"
} | tee "$ROOT/bench/results/preference_server.md"
rm -rf "$OUT"
