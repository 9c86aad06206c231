#!/usr/bin/python3
"""The paper's results tables (cart-pole, walker, humanoid) on this machine, built piece by piece.

Rows: error rate 0/10/20/30 % (a teacher flipping exactly E = 0..3 of every batch of 10) by method:
  hsbc-ref      HSBC with the reference code's vote threshold N - E - 1, i.e. gamma = (E + 1) / 10: the setting the
                paper's tables were made with, so the like-for-like column (spec, "Our decisions" 5)
  hsbc-matched  HSBC with gamma = E / 10 (one vote stricter: no slack for the true reward)
  hsbc-<g>      HSBC with gamma g whatever the error, e.g. hsbc-0.3 (the default session's setting)
  hsbc-auto     HSBC with gamma auto: each batch cut by the session's own estimate of the share of false labels
  bt            the Bradley-Terry ensemble ("PEBBLE")
  NAME          any other registered learner by its name (hsbc_session --learners), e.g. rime
Rounds as the paper (cart-pole 31 at 0 % / 51; walker 81 / 121; humanoid 101 / 151). Each session writes
<sessions>/<task>/<settings>_e<E>/seed<s>/ (settings: hsbc_g<gamma>, hsbc_gauto, or the learner's name: bt, rime), so one session serves every method
that names the same settings (hsbc-ref at 20 % is hsbc-0.3 at 20 %). Finished sessions are reused and unfinished
ones continue from their checkpoint (hsbc_session resume=true), so the script can be stopped and run again, or run a
row at a time:

  bench/table.py --task walker --errors 20 --methods hsbc-ref --seeds 1-5
  bench/table.py --task cartpole --methods hsbc-ref,hsbc-0.3,bt --seeds 1-10 --seeds-of bt=1-5
  bench/table.py --task walker --report-only         # only rebuild the table from finished sessions
  bench/table.py --task cartpole --teachers mistake:0.2,stoc:5,myopic:0.98 --methods hsbc-0.3 --seeds 1-5
                                                      # the paper's B-Pref row: rows by teacher instead of error rate,
                                                      # into <task>_bpref.md / .csv (first column: teacher)

Finished sessions' summary.json and rounds.csv are also kept in bench/results/sessions/ (--keep) as each finishes (a run
stopped or failed later keeps them too), which git tracks:
a new checkout counts them as finished, so a table built over several working sessions is not run twice. A finished
session is reused only with the settings this command gives it: one whose summary.json records others (another --set,
a changed default; hsbc_session --print-settings gives the command's) is refused, with the settings that differ;
the evaluation's settings (those --print-settings lists as evaluation_settings) may differ, and the report says so.

Results: bench/results/<task>_table.md (mean +- std over seeds, each seed's return, oracle, fraction of oracle,
the paper, pearson, wall time per session and per stage), bench/results/<task>_table.csv (header
error,method,seeds,mean,std,oracle,fraction,pearson,wall_s; error in percent) and <task>_table_seeds.csv (one row
per session), drawn as <task>_table.png; the .md ends with the sessions the command names that have not finished yet
(a method may have its own seeds: --seeds-of bt=1-5). --exe runs another build's hsbc_session (a frozen build, so that rebuilding this checkout does not
change what is measured); its config comes from --config-dir (default: this checkout's config/).
"""
import argparse
import concurrent.futures
import csv
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time

import machine_info  # bench/machine_info.py (this script's folder is on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
EXE = os.path.join(ROOT, ".catkin_ws/devel/lib/hsbc_alignment/hsbc_session")

# The paper's numbers (mean over 5 seeds, spec "Published results"); rounds (0 % / with errors) and default seeds.
TASKS = {
    "cartpole": {"oracle": 148.6, "rounds": (31, 51), "seeds": "1-10",
                 # the paper's B-Pref row (HSBC, its gamma 0.2 = the reference scripts' --err 2: our hsbc-0.3)
                 "bpref": {"mistake:0.2": 122.6, "stoc:5": 93.6, "myopic:0.98": 127.0},
                 "hsbc": (137.8, 137.0, 130.7, 111.3), "bt": (143.3, 101.4, 52.3, 42.8),
                 "rime": (None, None, 75.1, 81.1), "mae": (None, None, 98.6, 59.9), "tce": (None, None, 73.3, 52.0)},
    "walker": {"oracle": 473.0, "rounds": (81, 121), "seeds": "1-5",
               "hsbc": (459.5, 441.4, 447.1, 417.2), "bt": (444.4, 421.2, 401.9, 277.0),
               "rime": (None, None, 408.4, 310.2), "mae": (None, None, 425.5, 288.3), "tce": (None, None, 410.8, 345.6)},
    "humanoid": {"oracle": 206.7, "rounds": (101, 151), "seeds": "1-5",
                 "hsbc": (134.8, 148.0, 117.9, 106.5), "bt": (107.0, 85.6, 84.2, 69.3)},
}
CSV_HEADER = ["error", "method", "seeds", "mean", "std", "oracle", "fraction", "pearson", "wall_s"]
SEED_HEADER = ["error", "method", "seed", "return", "oracle", "fraction", "pearson", "wall_s", "threads",
               "t_rollout", "t_query", "t_train", "t_final_eval", "session"]


def seeds_arg(s):
    out = []
    for part in s.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return list(dict.fromkeys(out))  # each seed once, in the order given


def seeds_text(seeds, sep=", "):
    """1,2,3,5 -> '1-3, 5' for a report; with sep="," what seeds_arg reads."""
    runs = []
    for x in sorted(set(seeds)):
        if runs and x == runs[-1][1] + 1:
            runs[-1][1] = x
        else:
            runs.append([x, x])
    return sep.join("%d-%d" % (a, b) if b > a else "%d" % a for a, b in runs)


def method_settings(method, e):
    """(method, gamma) of a table method at E false labels per 10 (e: an int) or with a teacher (e: its spec, then
    hsbc-ref and hsbc-matched, which need E, are refused); ValueError for an unknown name. A name without "hsbc" is
    another registered learner (bt, or any added one: hsbc_session --learners), run without a gamma."""
    if method and method != "hsbc" and not method.startswith("hsbc-") and method.replace("_", "").isalnum():
        return method, None
    if method in ("hsbc-ref", "hsbc-matched") and not isinstance(e, int):
        raise ValueError("%s needs an error rate (flips:E), not a teacher; use hsbc-<gamma>" % method)
    if method == "hsbc-ref":
        return "hsbc", (e + 1) / 10.0
    if method == "hsbc-matched":
        return "hsbc", e / 10.0
    if method == "hsbc-auto":
        return "hsbc", "auto"
    if method.startswith("hsbc-"):
        try:
            g = float(method[5:])
        except ValueError:
            g = -1.0
        if 0.0 <= g < 1.0:
            return "hsbc", g
    raise ValueError("unknown method '%s' (hsbc-ref, hsbc-matched, hsbc-auto, hsbc-<gamma>, bt or another learner's "
                     "name)" % method)


def gamma_text(gamma):
    """A gamma as hsbc_session takes it: a number (shortest form) or auto."""
    return gamma if isinstance(gamma, str) else "%g" % gamma


def label(method):
    if method == "hsbc-ref":
        return "HSBC, reference threshold (gamma (E+1)/10)"
    if method == "hsbc-matched":
        return "HSBC, gamma E/10"
    if method == "hsbc-auto":
        return "HSBC, gamma auto"
    if method == "bt":
        return "BT (PEBBLE)"
    if method == "rime":
        return "RIME"
    if not method.startswith("hsbc-"):
        return method
    return "HSBC, gamma " + method[5:]


def condition_dir(e):
    """e<E> for flips:E; t-<spec> for a teacher (':' and '+' left out: mistake:0.2 -> t-mistake0.2)."""
    return "e%d" % e if isinstance(e, int) else "t-" + e.replace(":", "").replace("+", "_")


def condition_label(e):
    return "%d %%" % (10 * e) if isinstance(e, int) else "`%s`" % e


def session_dir(sessions, task, method, e, seed):
    kind, gamma = method_settings(method, e)
    name = kind if gamma is None else "hsbc_g%s" % gamma_text(gamma)
    return os.path.join(sessions, task, "%s_%s" % (name, condition_dir(e)), "seed%d" % seed)


def session_args(exe, config_dir, task, method, e, seed, outdir, threads, extra):
    kind, gamma = method_settings(method, e)
    rounds = TASKS[task]["rounds"][0 if e == 0 and isinstance(e, int) else 1]
    args = [exe, "--config", os.path.join(config_dir, "session.yaml"), "task=" + task, "method=" + kind,
            "teacher=" + ("flips:%d" % e if isinstance(e, int) else e), "seed=%d" % seed, "rounds=%d" % rounds, "threads=%d" % threads,
            "output_dir=" + outdir, "resume=true"]
    if gamma is not None:
        args.append("gamma=" + gamma_text(gamma))
    return args + list(extra)


def evaluation_settings(printed):
    """The keys that only the final evaluation reads, as a build's --print-settings names them
    ("evaluation_settings"). Builds before it named them (the frozen walker table build, f345d58) print none: for
    those, the evaluation settings of that build (task.eval_mppi.*, task.eval_length, eval_rollouts, eval_oracle)."""
    if isinstance(printed.get("evaluation_settings"), list):
        return set(printed["evaluation_settings"])
    return {k for k in printed["settings"]
            if k.startswith("task.eval_mppi.") or k in ("task.eval_length", "eval_rollouts", "eval_oracle")}


def settings_mismatches(exe, finished, env):
    """Finished sessions whose recorded settings (summary.json "settings") differ from what this command would run
    them with, as 'DIR: KEY X there, Y now; ...' lines; how many sessions could not be checked and why; and the keys
    only one side has (a build that added or retired a setting), which are not compared. The evaluation's settings
    are left out (the report names each session's evaluation and warns when they differ)."""
    wrong, unchecked, why, unknown = [], 0, "", set()
    by_args = {}
    for args, seed, outdir, summary in finished:
        if not isinstance(summary.get("settings"), dict):
            unchecked += 1  # written before summaries recorded their settings
            continue
        by_args.setdefault(tuple(a for a in args if not a.startswith("seed=") and not a.startswith("output_dir=")),
                           []).append((args, seed, outdir, summary["settings"]))
    for group in by_args.values():
        args = group[0][0]
        p = subprocess.run([args[0], "--print-settings"] + list(args[1:]), capture_output=True, text=True, env=env)
        try:
            printed = json.loads(p.stdout) if p.returncode == 0 else None
            expected, evaluation = (printed["settings"], evaluation_settings(printed)) if printed else (None, None)
        except (ValueError, KeyError, TypeError, AttributeError):
            expected = None
        if expected is None:
            unchecked += len(group)
            why = "%s --print-settings failed (%s)" % (args[0], (p.stderr.strip().splitlines() or ["rc %d" % p.returncode])[-1])
            continue
        for _, seed, outdir, got in group:
            want = dict(expected, seed=str(seed))
            diff = ["%s: %s there, %s now" % (k, got[k], want[k]) for k in sorted(set(want) & set(got))
                    if k not in evaluation and got[k] != want[k]]
            if diff:
                wrong.append("%s: %s" % (outdir, "; ".join(diff)))
            # a setting one side does not know (a build that added or retired it) is not a difference
            unknown.update(k for k in set(want) ^ set(got) if k not in evaluation)
    return wrong, unchecked, why, sorted(unknown)


def describe_evaluation(p, length):
    """A final evaluation's planner in words, from its settings (strings or numbers)."""
    spline = str(p.get("method")) == "spline"
    text = "%s %s/%s/%s" % ("the spline sampler" if spline else "MPPI", p.get("samples", "?"), p.get("horizon", "?"),
                            p.get("sigma", "?"))
    if spline:
        text += " (%s knots)" % p.get("knots", "?")
    text += " on the ensemble mean, %s steps" % length
    if str(p.get("rollouts", 1)) != "1":
        text += ", %s rollouts" % p["rollouts"]
    return text


def eval_description(config_dir, task, sets):
    """The final evaluation's planner as the task file gives it, with the run's --set task_overrides.eval_mppi.KEY=V
    and task_overrides.eval_length=V on top (for sessions whose summary.json does not name its evaluation): its words
    and its settings (with `length`; None when the task file could not be read)."""
    path = os.path.join(config_dir, "tasks", task + ".yaml")
    try:
        import yaml
        with open(path) as f:
            t = yaml.safe_load(f) or {}
    except Exception as err:  # no PyYAML, no file or a malformed one: the report is still written
        return "as in %s (not read: %s)" % (path, err), None
    p = dict(t.get("eval_mppi") or {})
    length = t.get("eval_length", "?")
    for s in sets:
        k, _, v = s.partition("=")
        if k.startswith("task_overrides.eval_mppi."):
            p[k[len("task_overrides.eval_mppi."):]] = v
        elif k == "task_overrides.eval_length":
            length = v
    return describe_evaluation(p, length), dict(p, length=length)


def same_setting(a, b):
    """A setting's value from a summary.json (a number) and from YAML or --set (a number or a string) alike."""
    try:
        return float(a) == float(b)
    except (TypeError, ValueError):
        return str(a) == str(b)


def sessions_evaluation(summaries, fallback, fallback_settings=None):
    """The final evaluation of a table's sessions, as their summary.json files name it. Sessions from before it was
    named are taken to have run the task file's (`fallback`, in words; `fallback_settings`): counted with the sessions
    that name the same settings, or else described by the task file's and marked so. More than one when they
    differ (in any setting), with how many sessions each. Returns (text, whether they differ)."""
    counts = {}
    named = {}  # key -> the evaluation a summary names
    unnamed = 0
    for r in summaries:
        ev = r.get("evaluation")
        if isinstance(ev, dict):
            key = json.dumps(ev, sort_keys=True)
            named[key] = ev
            counts.setdefault(key, [describe_evaluation(ev, ev.get("length", "?")), 0, 0])[1] += 1
        else:
            unnamed += 1
    if unnamed:
        match = [k for k, ev in sorted(named.items()) if fallback_settings is not None
                 and all(k2 in ev and same_setting(ev[k2], v) for k2, v in fallback_settings.items())]
        if match:  # what the task file gives is what other sessions name: the same evaluation
            counts[match[0]][1] += unnamed
            counts[match[0]][2] += unnamed
        else:
            text = fallback + " (as the task file gives it: the sessions' summary.json does not name it)"
            counts[text] = [text, unnamed, 0]
    if not counts:
        return fallback, False

    def words(text, n, untold, total=True):
        told = (" (%d session%s)" % (n, "" if n == 1 else "s")) if total else ""
        if untold:
            told += " (%s: their summary.json does not name it; the task file gives the same)" % (
                "all %d sessions" % n if untold == n else "%d of the %d sessions" % (untold, n))
        return text + told

    if len(counts) == 1:
        (text, n, untold), = counts.values()
        return words(text, n, untold, total=False), False
    texts = [t for t, _, _ in counts.values()]
    if len(set(texts)) < len(texts):  # they differ beyond what the words say: show the settings
        return "; ".join(words(k, n, u) for k, (_, n, u) in sorted(counts.items())), True
    return "; ".join(words(t, n, u) for t, n, u in sorted(counts.values())), True


def stage_times(outdir):
    """Seconds spent per stage over the rounds (rounds.csv) and in the final evaluation (the rest of the wall)."""
    t = {"t_rollout": 0.0, "t_query": 0.0, "t_train": 0.0, "t_round": 0.0}
    try:
        with open(os.path.join(outdir, "rounds.csv")) as f:
            for row in csv.DictReader(f):
                for k in t:
                    t[k] += float(row[k] or 0)
    except (OSError, ValueError, KeyError):
        return None
    return t


def commit(path):
    try:
        c = subprocess.check_output(["git", "-C", path, "rev-parse", "--short", "HEAD"], text=True,
                                    stderr=subprocess.DEVNULL).strip()
        dirty = subprocess.check_output(["git", "-C", path, "status", "--porcelain", "--untracked-files=no"],
                                        text=True).strip()
        return c + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def fmt(x, spec="%.1f"):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else spec % x


def chart_command(base, methods, paper_marks):
    """plot_session.py drawing base.csv as base.png, its bars in the order of --methods (a comma-separated list)."""
    return ["/usr/bin/python3", os.path.join(ROOT, "scripts/plot_session.py"), "--table", base + ".csv",
            "-o", base + ".png", "--methods", methods] + list(paper_marks)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="cartpole", choices=sorted(TASKS))
    ap.add_argument("--errors", default="0,10,20,30", help="error rates in %% (multiples of 10)")
    ap.add_argument("--methods", default="hsbc-ref,hsbc-0.3,bt")
    ap.add_argument("--teachers", default="", help="rows by teacher instead of error rate: comma-separated teacher "
                    "specs (e.g. mistake:0.2,stoc:5,myopic:0.98), written to <task>_bpref.md / .csv")
    ap.add_argument("--seeds", type=seeds_arg, default=None, help="e.g. 1-5 or 1,3 (default: cart-pole 1-10, walker 1-5)")
    ap.add_argument("--seeds-of", action="append", default=[], metavar="METHOD=SEEDS",
                    help="one method's seeds instead of --seeds, e.g. --seeds-of bt=1-5 (repeatable)")
    ap.add_argument("--threads", type=int, default=2, help="threads per session")
    ap.add_argument("--jobs", type=int, default=1,
                    help="sessions run at once (results do not depend on it: a seed gives the same session whatever "
                         "the threads; wall times do)")
    ap.add_argument("--exe", default=EXE, help="the hsbc_session to run (default: this checkout's build)")
    ap.add_argument("--config-dir", default=os.path.join(ROOT, "config"),
                    help="session.yaml and tasks/ of the sessions (default: this checkout's)")
    ap.add_argument("--out", default=None, help="the table file (default bench/results/<task>_table.md)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--note", default="", help="a paragraph for the table file, e.g. which builds ran which sessions")
    ap.add_argument("--sessions", default=os.path.join(ROOT, "bench/out"),
                    help="where sessions are kept (and reused), under <task>/")
    ap.add_argument("--keep", default=os.path.join(ROOT, "bench/results/sessions"),
                    help="finished sessions' summary.json and rounds.csv are copied here (tracked by git, small), and "
                         "sessions found here count as finished, so a table goes on in a new checkout ('' : off)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a session override for every session, e.g. --set hsbc.mu=1.0 (use another --sessions)")
    a = ap.parse_args()
    spec = TASKS[a.task]
    seeds = a.seeds if a.seeds is not None else seeds_arg(spec["seeds"])
    seeds_of = {}
    for x in a.seeds_of:
        m, sep, v = x.partition("=")
        if m in seeds_of:
            sys.exit("table: --seeds-of names %s more than once" % m)
        try:
            seeds_of[m] = seeds_arg(v) if sep else []
        except ValueError:
            seeds_of[m] = []
        if not seeds_of[m]:
            sys.exit("table: --seeds-of takes METHOD=SEEDS, e.g. bt=1-5 (got '%s')" % x)
    by_teacher = bool(a.teachers)
    out = a.out or os.path.join(ROOT, "bench/results/%s_%s.md" % (a.task, "bpref" if by_teacher else "table"))
    if by_teacher:
        errors = [t.strip() for t in a.teachers.split(",") if t.strip()]
    else:
        try:
            errors = [int(x) // 10 for x in a.errors.split(",")]
            if any(e < 0 or e > 9 for e in errors):
                raise ValueError
        except ValueError:
            sys.exit("table: --errors takes percentages 0..90 in steps of 10, e.g. 0,10,20,30 (got '%s')" % a.errors)
    methods = a.methods.split(",")
    if len(set(methods)) < len(methods):
        sys.exit("table: --methods names a method more than once (%s)" % a.methods)
    for m in seeds_of:
        if m not in methods:
            sys.exit("table: --seeds-of %s: not one of --methods (%s)" % (m, a.methods))
    for m in methods:
        try:
            method_settings(m, errors[0] if by_teacher else 0)
        except ValueError as err:
            sys.exit("table: %s" % err)
    if a.jobs < 1:
        sys.exit("table: --jobs must be >= 1")
    if not a.report_only and not os.access(a.exe, os.X_OK):
        sys.exit("table: %s not built; run scripts/setup.sh first (or name a build with --exe)" % a.exe)

    todo = [(m, e, s, session_dir(a.sessions, a.task, m, e, s)) for e in errors for m in methods
            for s in seeds_of.get(m, seeds)]
    env = dict(os.environ, HSBC_CONFIG_DIR=a.config_dir)
    kept_files = ("summary.json", "rounds.csv")

    def kept_dir(outdir):
        return os.path.join(a.keep, os.path.relpath(outdir, a.sessions))

    def copy_kept_files(src, dst):
        os.makedirs(dst, exist_ok=True)
        for name in kept_files:
            if os.path.exists(os.path.join(src, name)):
                shutil.copyfile(os.path.join(src, name), os.path.join(dst, name))

    def keep(outdir):  # a finished session's summary and rounds into the tracked tree, as soon as it is finished
        if a.keep and os.path.exists(os.path.join(outdir, "summary.json")):
            copy_kept_files(outdir, kept_dir(outdir))

    if a.keep:  # sessions finished in an earlier checkout
        for item in todo:
            k = kept_dir(item[3])
            if not os.path.exists(os.path.join(item[3], "summary.json")) and os.path.exists(os.path.join(k, "summary.json")):
                copy_kept_files(k, item[3])

    if not a.report_only or os.access(a.exe, os.X_OK):  # a finished session of other settings is never reused
        finished = []
        for m, e, s, outdir in todo:
            if any(f[2] == outdir for f in finished):  # one session can serve two methods (hsbc-ref and hsbc-0.3 at 20 %)
                continue
            try:
                with open(os.path.join(outdir, "summary.json")) as f:
                    finished.append((session_args(a.exe, a.config_dir, a.task, m, e, s, outdir, a.threads, a.set), s,
                                     outdir, json.load(f)))
            except (OSError, ValueError):
                continue
        wrong, unchecked, why, unknown = settings_mismatches(a.exe, finished, env)
        if wrong:
            sys.exit("table: finished sessions with other settings than this command gives them; they would be "
                     "mixed into its rows:\n  %s\nmove them away, or give this command its own --sessions and --keep "
                     "directories" % "\n  ".join(wrong))
        if unchecked:
            print("table: note: the settings of %d finished session%s not checked against this command's: %s" % (
                unchecked, " was" if unchecked == 1 else "s were",
                why or "their summary.json does not record them (an earlier build wrote it)"), file=sys.stderr)
        if unknown:
            print("table: note: settings known to this build or to finished sessions' but not both, not compared: %s" %
                  ", ".join(unknown), file=sys.stderr)

    def run(item):
        m, e, s, outdir = item
        print("running %s: %s, %s, seed %d ..." % (a.task, label(m), condition_label(e), s), flush=True)
        t0 = time.time()
        os.makedirs(outdir, exist_ok=True)
        with open(os.path.join(outdir, "session.log"), "a") as log:
            rc = subprocess.call(session_args(a.exe, a.config_dir, a.task, m, e, s, outdir, a.threads, a.set),
                                 stdout=log, stderr=subprocess.STDOUT, env=env)
        print("  %s %s seed %d: %s in %.0f s" % (label(m), condition_label(e), s, "done" if rc == 0 else
                                                       "FAILED (rc %d)" % rc, time.time() - t0), flush=True)
        if rc == 0:
            keep(outdir)  # kept even if this run is stopped before its table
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
                    sys.exit("table: session failed (rc %d), see %s/session.log" % (rc, outdir))

    results = {}
    seed_rows = []
    for m, e, s, outdir in todo:
        path = os.path.join(outdir, "summary.json")
        if not os.path.exists(path):
            continue
        keep(outdir)
        with open(path) as f:
            r = json.load(f)
        st = stage_times(outdir) or {}
        r["_stages"] = st
        r["_seed"] = s
        r["_dir"] = outdir
        results.setdefault((m, e), []).append(r)
        final_eval = r["wall_seconds"] - st["t_round"] if st else None
        seed_rows.append([10 * e if isinstance(e, int) else e, m, s, r["learned_return"], r["oracle_return"], r["fraction_of_oracle"], r["pearson"],
                          r["wall_seconds"], r.get("threads", ""), st.get("t_rollout"), st.get("t_query"),
                          st.get("t_train"), final_eval, os.path.relpath(outdir, a.sessions)])

    by_dir = {r["_dir"]: r for rs in results.values() for r in rs}  # a session two methods share, once
    eval_text, mixed_eval = sessions_evaluation(list(by_dir.values()),
                                                *eval_description(a.config_dir, a.task, a.set))
    if mixed_eval:
        print("table: warning: the sessions were not all evaluated the same way: %s" % eval_text, file=sys.stderr)
    cmd = "bench/table.py --task %s %s --methods %s --seeds %s%s%s" % (
        a.task, "--teachers " + a.teachers if by_teacher else "--errors " + a.errors, a.methods, seeds_text(seeds, ","),
        "".join(" --seeds-of %s=%s" % (m, seeds_text(v, ",")) for m, v in seeds_of.items()),
        "".join(" --set " + x for x in a.set))
    teacher_line = ("Teacher: as named in each row (include/hsbc_alignment/core/teacher.hpp); %d rounds" %
                    spec["rounds"][1]) if by_teacher else (
        "Teacher: exactly E of every 10 labels flipped (E = error / 10 %%); %d rounds at 0 %%, %d otherwise" %
        (spec["rounds"][0], spec["rounds"][1]))
    lines = ["# %s table (the paper's protocol) on this machine" % a.task.capitalize(), "",
             "report from commit %s, %s; sessions run by %s; %s, %s" % (
                 commit(ROOT), time.strftime("%Y-%m-%d", time.gmtime()), a.exe, machine_info.cpu(), platform.platform()),
             "",
             "%s; final "
             "evaluation: %s, ground-truth return; oracle: the same planner on the ground truth. Command: `%s`. "
             "Wall time per session with the threads it used (sessions run two at a time on 2 cores take about twice "
             "as long); stages: MPPI rollouts / training / final evaluation (learned + oracle), means over seeds." % (
                 teacher_line, ("SESSIONS EVALUATED DIFFERENTLY: " if mixed_eval else "") + eval_text, cmd), "",
             ] + ([a.note, ""] if a.note else []) + [
             "| %s | method | seeds | return (mean ± std) | per seed | oracle | fraction of oracle | paper | pearson "
             "| wall per session (threads) | rollouts / train / final eval |" % ("teacher" if by_teacher else "error"),
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    csv_rows = []
    paper_marks = []  # the paper's fractions of the oracle, for the chart
    for e in errors:
        for m in methods:
            rs = sorted(results.get((m, e), []), key=lambda r: r["_seed"])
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
            st = [r["_stages"] for r in rs if r["_stages"]]
            stages = "-"
            if st:
                ev = statistics.mean(r["wall_seconds"] - r["_stages"]["t_round"] for r in rs if r["_stages"])
                stages = "%.0f / %.0f / %.0f s" % (statistics.mean(x["t_rollout"] for x in st),
                                                   statistics.mean(x["t_train"] for x in st), ev)
            if by_teacher:  # the paper's B-Pref row is HSBC at its gamma 0.2, i.e. our hsbc-0.3
                paper = spec.get("bpref", {}).get(e) if m == "hsbc-0.3" else None
            else:
                kind = "hsbc" if m == "hsbc-ref" else m  # the paper's HSBC column is the reference threshold
                paper = spec[kind][e] if e < 4 and kind in spec and kind != "hsbc-0.3" and kind in (
                    "hsbc", "bt", "rime", "mae", "tce") else None
            paper_s = "%.1f (%.2f)" % (paper, paper / spec["oracle"]) if paper else "-"
            if paper and not by_teacher:
                paper_marks += ["--paper", "%s:%d=%.4f" % (m, 10 * e, paper / spec["oracle"])]
            pm = statistics.mean(pear) if pear else None
            lines.append("| %s | %s | %d | %.1f ± %.1f | %s | %.1f | %.3f | %s | %s | %.0f s (%s) | %s |" % (
                condition_label(e), label(m), len(rs), mean, std, " ".join("%.0f" % x for x in ret), om, mean / om, paper_s,
                fmt(pm, "%.2f"), statistics.mean(wall), "/".join(map(str, thr)), stages))
            csv_rows.append([e if by_teacher else 10 * e, m, len(rs), "%.3f" % mean, "%.3f" % std, "%.3f" % om, "%.4f" % (mean / om),
                             "" if pm is None else "%.4f" % pm, "%.1f" % statistics.mean(wall)])
    missing = {}  # the sessions this command names that have not finished, so a table built piece by piece says so
    for e in errors:  # (error, the session folders) -> the methods they serve, their seeds
        for m in methods:
            done = set(r["_seed"] for r in results.get((m, e), []))
            left = [s for s in seeds_of.get(m, seeds) if s not in done]
            if left:
                dirs = tuple(session_dir(a.sessions, a.task, m, e, s) for s in left)
                missing.setdefault((e, dirs), ([], left))[0].append(m)
    if missing:
        unfinished = set(d for _, dirs in missing for d in dirs)
        lines += ["", "**Not run yet** (%d session%s): %s." % (
            len(unfinished), "" if len(unfinished) == 1 else "s",
            "; ".join("%s, %s: seed%s %s" % (" = ".join(label(m) for m in ms), condition_label(e),
                                             "s" if len(left) > 1 else "", seeds_text(left))
                      for (e, _), (ms, left) in missing.items()))]
    text = "\n".join(lines) + "\n"
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as f:
        f.write(text)
    base = out[:-3] if out.endswith(".md") else out
    with open(base + ".csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow((["teacher"] + CSV_HEADER[1:]) if by_teacher else CSV_HEADER)
        w.writerows(csv_rows)
    with open(base + "_seeds.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow((["teacher"] + SEED_HEADER[1:]) if by_teacher else SEED_HEADER)
        w.writerows([["" if v is None else ("%.4f" % v if isinstance(v, float) else v) for v in row] for row in seed_rows])
    print(text)
    print("wrote %s, %s.csv, %s_seeds.csv" % (out, base, base))
    if csv_rows and not by_teacher:  # the table as fraction-of-oracle bars
        rc = subprocess.call(chart_command(base, a.methods, paper_marks))
        if rc != 0:
            print("table: no %s.png (plot_session.py failed)" % base)


if __name__ == "__main__":
    main()
