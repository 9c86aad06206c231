#!/usr/bin/python3
"""Fault injection: kills a node of a running session (or the ROS master) with SIGKILL at a seeded random moment,
and counts how the session ends, against an uninterrupted one.

    bench/faults.py [--kills 10] [--seed 1] [--targets learner,preference_server,...] [--out FILE.md] [--work DIR]

Each session is `scripts/run_session.sh` (HSBC_NO_SETUP=1: the build must exist) with a master of its own on a
private port, a short cart-pole session (12 rounds of 10 labels, small planners). For each target: one
uninterrupted reference session, then --kills sessions, each killing the target once, at a moment of the session's
progress drawn with a recorded seed: a number of answers A uniform in [0, all of them] and a delay uniform in
[0, 2] s: the kill comes that long after the dataset first holds A answers (so it may fall in the random rounds,
while queries wait, in training, or in the final evaluation, whatever the machine's speed).
Targets: learner, preference_server, planner_1, synthetic_teacher, clip_renderer (learn_human.launch with the
teacher answering every query), master (the rosmaster process run_session.sh keeps up).

Outcome of a kill:
  same       the session ended by itself (exit status 0) with ensemble.txt and labels.csv byte-identical to the
             reference's
  different  it ended by itself, with another result
  failed     it ended with a non-zero exit status
  hung       it did not end within --timeout seconds (then stopped)
  not killed the session ended before the moment came (or the target never came up)
Also per kill: the seconds lost (wall time minus the reference's), answers lost (answers in the reference's
labels.csv missing from this session's dataset), queries asked twice (a query id recorded twice in the dataset), and
second answers refused (answers sent again after a restart that the server had already).
Writes a markdown table (--out) and prints it; the per-kill rows go to <out>.csv.
"""
import argparse
import collections
import csv
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import xmlrpc.client

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL = ("members=8 max_rollouts_per_round=3 eval_oracle=false eval_clip=false task_overrides.random_rounds=2 "
         "task_overrides.train_length=60 task_overrides.eval_length=30 task_overrides.train_mppi.samples=64 "
         "task_overrides.train_mppi.horizon=10 task_overrides.eval_mppi.samples=64 task_overrides.eval_mppi.horizon=10")
TARGETS = ["learner", "preference_server", "planner_1", "synthetic_teacher", "clip_renderer", "master"]


def session_command(target, session_dir, rounds, seed):
    cmd = [os.path.join(ROOT, "scripts", "run_session.sh")]
    if target == "clip_renderer":  # the renderer is in the people's launch; the teacher answers every query
        cmd += ["learn_human.launch", "simulated_labels:=100000", "teacher:=flips:2"]
    else:
        cmd += ["teacher:=flips:2"]
    cmd += ["session_dir:=" + session_dir, "rounds:=%d" % rounds, "seed:=%d" % seed, "threads:=2"]
    return cmd + SMALL.split()


def node_pid(master_uri, name):
    """The pid of a registered node, or None."""
    try:
        m = xmlrpc.client.ServerProxy(master_uri)
        code, _, uri = m.lookupNode("/faults", "/" + name)
        if code != 1:
            return None
        code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/faults")
        return pid if code == 1 else None
    except (OSError, xmlrpc.client.Error):
        return None


def master_pid(port):
    out = subprocess.run(["pgrep", "-f", "rosmaster --core -p %d" % port], stdout=subprocess.PIPE, text=True).stdout
    pids = [int(p) for p in out.split()]
    return pids[0] if pids else None


def dataset_counts(path):
    """(answered ids, query ids recorded more than once) of a preference dataset."""
    answered, queries = collections.Counter(), collections.Counter()
    try:
        with open(path) as f:
            for line in f:
                parts = line.split(" ", 2)
                if len(parts) >= 2 and parts[0] in ("A", "Q"):
                    (answered if parts[0] == "A" else queries)[parts[1]] += 1
    except OSError:
        pass
    return answered, sum(1 for c in queries.values() if c > 1)


def label_ids(path):
    ids = set()
    try:
        with open(path) as f:
            r = csv.DictReader(f)
            for row in r:
                ids.add(row.get("query_id") or row.get("id"))
    except OSError:
        pass
    return ids


def same_file(a, b):
    try:
        with open(a, "rb") as fa, open(b, "rb") as fb:
            return fa.read() == fb.read()
    except OSError:
        return False


def answers_on_disk(path):
    try:
        with open(path, "rb") as f:
            return sum(1 for line in f if line.startswith(b"A "))
    except OSError:
        return 0


def run_session(target, session_dir, port, args, kill=None, log_path=None):
    """Runs one session. kill = (answers, delay): the target is killed `delay` s after the dataset first holds that
    many answers (and the target is up). Returns a dict of what happened: exit status, wall time, when the target
    was up, when it was killed, and the answers on disk then."""
    shutil.rmtree(session_dir, ignore_errors=True)
    os.makedirs(os.path.dirname(session_dir), exist_ok=True)
    env = dict(os.environ, HSBC_NO_SETUP="1", ROS_MASTER_URI="http://localhost:%d" % port,
               PATH="/usr/bin:" + os.environ.get("PATH", ""))
    env.pop("ROS_IP", None)
    log = open(log_path or os.devnull, "w")
    t0 = time.monotonic()
    p = subprocess.Popen(session_command(target, session_dir, args.rounds, args.session_seed), env=env, stdout=log,
                         stderr=subprocess.STDOUT, start_new_session=True)
    res = {"killed_at": None, "pid": None, "up_at": None, "answers_at_kill": None}
    master_uri = "http://localhost:%d" % port
    dataset = os.path.join(session_dir, "preferences.log")
    try:
        reached = None  # when the dataset first held kill[0] answers
        while kill is not None and p.poll() is None and time.monotonic() - t0 < args.timeout:
            pid = master_pid(port) if target == "master" else node_pid(master_uri, target)
            if pid and res["up_at"] is None:
                res["up_at"] = time.monotonic() - t0
            if reached is None and answers_on_disk(dataset) >= kill[0]:
                reached = time.monotonic()
            if pid and reached is not None and time.monotonic() - reached >= kill[1]:
                n = answers_on_disk(dataset)
                os.kill(pid, signal.SIGKILL)
                res["killed_at"], res["pid"], res["answers_at_kill"] = time.monotonic() - t0, pid, n
                break
            time.sleep(0.05)
        try:
            rc = p.wait(timeout=max(1.0, args.timeout - (time.monotonic() - t0)))
            res["hung"] = False
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGINT)
            try:
                rc = p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                rc = p.wait()
            res["hung"] = True
        res["wall"] = time.monotonic() - t0
    finally:
        log.close()
        try:  # whatever is left of the session's processes (its own process group)
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if p.poll() is None:
            p.wait()
    res["rc"] = rc
    return res


def count_log_lines(log_path, is_counted):
    n = 0
    try:
        with open(log_path, errors="replace") as f:
            n = sum(1 for line in f if is_counted(line))
    except OSError:
        pass
    return n


def count_refused_repeats(log_path):
    return count_log_lines(log_path, lambda line: "is already answered" in line)


def restarts(log_path):
    return count_log_lines(log_path, lambda line: "[respawn]" in line and "starting it again" in line or
                           "[run_session] the ROS master" in line)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=10, help="kills per target (default 10)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the kill moments (default 1)")
    ap.add_argument("--targets", default=",".join(TARGETS), help="comma-separated (default: all)")
    ap.add_argument("--rounds", type=int, default=12, help="rounds of each session (default 12)")
    ap.add_argument("--session-seed", type=int, default=3, help="the sessions' seed (default 3)")
    ap.add_argument("--timeout", type=float, default=240, help="s before a session counts as hung (default 240)")
    ap.add_argument("--work", default="/tmp/hsbc_faults", help="session directories and logs")
    ap.add_argument("--port", type=int, default=11700, help="the private masters' port (default 11700)")
    ap.add_argument("--out", default="", help="markdown file to write (default: print only)")
    args = ap.parse_args(argv)
    targets = [t for t in args.targets.split(",") if t]
    for t in targets:
        if t not in TARGETS:
            ap.error("unknown target '%s' (known: %s)" % (t, ", ".join(TARGETS)))
    if args.kills < 0 or args.rounds < 1:
        ap.error("--kills must be >= 0 and --rounds >= 1")
    os.makedirs(args.work, exist_ok=True)
    rows, summary = [], []
    for t in targets:
        ref_dir = os.path.join(args.work, t, "reference")
        ref_log = ref_dir + ".log"
        ref = run_session(t, ref_dir, args.port, args, log_path=ref_log)
        if ref["rc"] != 0 or ref["hung"]:
            sys.exit("faults: the uninterrupted %s session did not end cleanly (exit %s); see %s" % (t, ref["rc"], ref_log))
        ref_labels = label_ids(os.path.join(ref_dir, "labels.csv"))
        total = answers_on_disk(os.path.join(ref_dir, "preferences.log"))
        print("%s: reference session %.1f s" % (t, ref["wall"]), flush=True)
        outcomes = collections.Counter()
        lost_s = []
        for k in range(1, args.kills + 1):
            rng = random.Random("%d/%s/%d" % (args.seed, t, k))
            at = (rng.randint(0, total), rng.uniform(0.0, 2.0))
            d = os.path.join(args.work, t, "kill%02d" % k)
            log_path = d + ".log"
            r = run_session(t, d, args.port, args, kill=at, log_path=log_path)
            answered, repeated = dataset_counts(os.path.join(d, "preferences.log"))
            lost = len([i for i in ref_labels if i and i not in answered]) if not r["hung"] else None
            if r["killed_at"] is None:
                outcome = "not killed"
            elif r["hung"]:
                outcome = "hung"
            elif r["rc"] != 0:
                outcome = "failed"
            elif same_file(os.path.join(ref_dir, "ensemble.txt"), os.path.join(d, "ensemble.txt")) and \
                    same_file(os.path.join(ref_dir, "labels.csv"), os.path.join(d, "labels.csv")):
                outcome = "same"
            else:
                outcome = "different"
            outcomes[outcome] += 1
            if outcome in ("same", "different"):
                lost_s.append(r["wall"] - ref["wall"])
            row = {"target": t, "kill": k, "seed": "%d/%s/%d" % (args.seed, t, k), "kill_after_answers": at[0],
                   "then_s": "%.2f" % at[1],
                   "answers_at_kill": "" if r["answers_at_kill"] is None else r["answers_at_kill"],
                   "killed_at_s": "" if r["killed_at"] is None else "%.2f" % r["killed_at"], "outcome": outcome,
                   "exit": r["rc"], "wall_s": "%.1f" % r["wall"], "seconds_lost": "%.1f" % (r["wall"] - ref["wall"]),
                   "restarts": restarts(log_path), "answers_lost": "" if lost is None else lost,
                   "asked_twice": repeated, "second_answers_refused": count_refused_repeats(log_path)}
            rows.append(row)
            print("  kill %d at %.1f s (%s answers on disk): %s (exit %s, %.1f s, %s answers lost, %d asked twice)" %
                  (k, r["killed_at"] or -1, row["answers_at_kill"], outcome, r["rc"], r["wall"], row["answers_lost"],
                   repeated), flush=True)
            if outcome == "same":
                shutil.rmtree(d, ignore_errors=True)
        mean = lambda v: sum(v) / len(v) if v else float("nan")  # noqa: E731
        trows = [x for x in rows if x["target"] == t]
        summary.append((t, args.kills, outcomes, mean(lost_s), max(lost_s) if lost_s else float("nan"),
                        sum(int(x["answers_lost"] or 0) for x in trows), sum(x["asked_twice"] for x in trows),
                        sum(x["second_answers_refused"] for x in trows), ref["wall"]))
    lines = ["| killed | kills | same result | different | failed | hung | not killed | seconds lost (mean / max) | "
             "answers lost | asked twice | second answers refused | uninterrupted session |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t, n, o, m, mx, lost, twice, refused, wall in summary:
        lines.append("| %s | %d | %d | %d | %d | %d | %d | %.1f / %.1f | %d | %d | %d | %.1f s |" %
                     (t, n, o["same"], o["different"], o["failed"], o["hung"], o["not killed"], m, mx, lost, twice,
                      refused, wall))
    text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
        with open(os.path.splitext(args.out)[0] + ".csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0].keys()) if rows else ["target"])
            w.writeheader()
            w.writerows(rows)
        print("wrote %s and %s" % (args.out, os.path.splitext(args.out)[0] + ".csv"))
    bad = sum(o["failed"] + o["hung"] + o["different"] for _, _, o, *_ in summary)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
