#!/usr/bin/python3
"""The paper's cartpole table on this machine.

Rows: error rate 0/10/20/30 % (a teacher flipping exactly E = 0..3 of every batch of 10), methods
  hsbc      HSBC with gamma matched to the error (gamma = E / 10, as the paper did)
  hsbc03    HSBC with gamma fixed at 0.3 whatever the error
  hsbcref   HSBC with the reference code's vote threshold N - E - 1 (gamma = (E + 1) / 10): one vote more than
            gamma matched allows, which is how the paper's table was produced (spec, "Our decisions" 1)
  bt        the Bradley-Terry ensemble ("PEBBLE")
5 seeds each; 31 rounds at 0 %, 51 otherwise. Each session writes bench/out/cartpole/<method>_e<E>/seed<s>/;
finished sessions are reused and unfinished ones continue from their checkpoint (hsbc_session resume=true), so the
script can be stopped and resumed, or run a subset of rows:

  bench/cartpole_table.py                       # everything (60 sessions, several hours on 2 cores)
  bench/cartpole_table.py --errors 20,30 --methods hsbc,bt --seeds 1-5
  bench/cartpole_table.py --report-only         # only rebuild the table from finished sessions

The table (mean +- std over seeds, oracle, fraction of oracle, wall time per session) goes to
bench/results/cartpole_table.md, with the commit and the machine.
"""
import argparse
import concurrent.futures
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import machine_info  # bench/machine_info.py (this script's folder is on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXE = os.path.join(ROOT, ".catkin_ws/devel/lib/hsbc_alignment/hsbc_session")
PAPER = {  # mean over 5 seeds, from the spec
    ("hsbc", 0): 137.8, ("hsbc", 1): 137.0, ("hsbc", 2): 130.7, ("hsbc", 3): 111.3,
    ("bt", 0): 143.3, ("bt", 1): 101.4, ("bt", 2): 52.3, ("bt", 3): 42.8,
}
PAPER_ORACLE = 148.6
LABEL = {"hsbc": "HSBC, gamma matched", "hsbc03": "HSBC, gamma 0.3", "hsbcref": "HSBC, reference threshold (gamma (E+1)/10)",
         "bt": "BT (PEBBLE)"}


def seeds_arg(s):
    out = []
    for part in s.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def session_args(method, e, seed, outdir, threads, extra=()):
    gamma = {"hsbc": e / 10.0, "hsbc03": 0.3, "hsbcref": (e + 1) / 10.0, "bt": 0.2}[method]
    return [EXE, "--config", os.path.join(ROOT, "config/session.yaml"), "task=cartpole",
            "method=" + ("bt" if method == "bt" else "hsbc"), "teacher=flips:%d" % e, "gamma=%g" % gamma,
            "seed=%d" % seed, "rounds=%d" % (31 if e == 0 else 51), "threads=%d" % threads, "output_dir=" + outdir, "resume=true"] + list(extra)


def machine():
    return "%s, %s" % (machine_info.cpu(), platform.platform())


def commit():
    try:
        c = subprocess.check_output(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], text=True).strip()
        dirty = subprocess.check_output(["git", "-C", ROOT, "status", "--porcelain"], text=True).strip()
        return c + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--errors", default="0,10,20,30", help="error rates in %% (multiples of 10)")
    ap.add_argument("--methods", default="hsbc,hsbc03,bt")
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("1-5"))
    ap.add_argument("--threads", type=int, default=2, help="threads per session")
    ap.add_argument("--jobs", type=int, default=1,
                    help="sessions run at once (results do not depend on it: a seed gives the same session whatever "
                         "the threads; wall times do)")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench/results/cartpole_table.md"))
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--sessions", default=os.path.join(ROOT, "bench/out/cartpole"),
                    help="where sessions are kept (and reused)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a session override for every session, e.g. --set hsbc.train_met_batches=true")
    a = ap.parse_args()
    errors = [int(x) // 10 for x in a.errors.split(",")]
    methods = a.methods.split(",")
    for m in methods:
        if m not in LABEL:
            sys.exit("cartpole_table: unknown method '%s' (hsbc, hsbc03, hsbcref, bt)" % m)
    if not a.report_only and not os.access(EXE, os.X_OK):
        sys.exit("cartpole_table: %s not built; run scripts/setup.sh first" % EXE)

    if a.jobs < 1:
        sys.exit("cartpole_table: --jobs must be >= 1")
    todo = []
    for e in errors:
        for m in methods:
            for s in a.seeds:
                # the same settings, run once: gamma 0.3 at 30 % is gamma matched, at 20 % the reference threshold
                same = "hsbc" if (m == "hsbc03" and e == 3) else "hsbc03" if (m == "hsbcref" and e == 2) else m
                outdir = os.path.join(a.sessions, "%s_e%d/seed%d" % (same, e, s))
                todo.append((m, e, s, outdir))

    def run(item):
        m, e, s, outdir = item
        print("running %s error %d%% seed %d ..." % (LABEL[m], 10 * e, s), flush=True)
        t0 = time.time()
        os.makedirs(outdir, exist_ok=True)
        with open(os.path.join(outdir, "session.log"), "w") as log:
            rc = subprocess.call(session_args(m, e, s, outdir, a.threads, a.set), stdout=log, stderr=subprocess.STDOUT)
        print("  %s error %d%% seed %d: %s in %.0f s" % (LABEL[m], 10 * e, s, "done" if rc == 0 else "FAILED (rc %d)" % rc,
                                                       time.time() - t0), flush=True)
        return rc, outdir

    if not a.report_only:
        pending, seen = [], set()
        for item in todo:
            if not os.path.exists(os.path.join(item[3], "summary.json")) and item[3] not in seen:
                seen.add(item[3])
                pending.append(item)
        with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as ex:
            for rc, outdir in ex.map(run, pending):
                if rc != 0:
                    sys.exit("cartpole_table: session failed (rc %d), see %s/session.log" % (rc, outdir))

    results = {}
    for m, e, s, outdir in todo:
        summary = os.path.join(outdir, "summary.json")
        if os.path.exists(summary):
            with open(summary) as f:
                results.setdefault((m, e), []).append(json.load(f))

    lines = ["# Cartpole table (the paper's Table 1 protocol) on this machine", "",
             "commit %s, %s, %s" % (commit(), time.strftime("%Y-%m-%d", time.gmtime()), machine()), "",
             "Teacher: exactly E of every 10 labels flipped (E = error / 10 %%); 31 rounds at 0 %%, 51 otherwise; "
             "final evaluation: MPPI 512/25/0.75 on the ensemble mean, 200 steps, ground-truth return. "
             "Command: `bench/cartpole_table.py --errors %s --methods %s --seeds %s%s`. Wall times are per session, "
             "with the threads it used; sessions run two at a time on 2 cores take about twice as long as alone." %
             (a.errors, a.methods, ",".join(map(str, a.seeds)), "".join(" --set " + x for x in a.set)), "",
             "| error | method | seeds | return (mean ± std) | oracle | fraction of oracle | paper | pearson | wall per session (threads) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for e in errors:
        for m in methods:
            rs = results.get((m, e), [])
            if not rs:
                continue
            ret = [r["learned_return"] for r in rs]
            orc = [r["oracle_return"] for r in rs]
            wall = [r["wall_seconds"] for r in rs]
            thr = sorted(set(r.get("threads", 0) for r in rs))
            pear = [r["pearson"] for r in rs if r["pearson"] is not None]
            mean = statistics.mean(ret)
            std = statistics.stdev(ret) if len(ret) > 1 else 0.0
            om = statistics.mean(orc)
            paper = PAPER.get(("bt" if m == "bt" else "hsbc", e)) if m in ("hsbc", "hsbcref", "bt") else None
            paper_s = "%.1f (%.2f)" % (paper, paper / PAPER_ORACLE) if paper else "-"
            lines.append("| %d %% | %s | %d | %.1f ± %.1f | %.1f | %.3f | %s | %s | %.0f s (%s) |" % (
                10 * e, LABEL[m], len(rs), mean, std, om, mean / om, paper_s,
                "%.2f" % statistics.mean(pear) if pear else "-", statistics.mean(wall), "/".join(map(str, thr))))
    text = "\n".join(lines) + "\n"
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        f.write(text)
    print(text)
    print("wrote " + a.out)


if __name__ == "__main__":
    main()
