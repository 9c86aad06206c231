#!/usr/bin/python3
"""scripts/plot_session.py on synthetic session directories: one with a ground truth (summary.json, an evaluation
every 10 rounds, an added column), one without (empty false_labels and eval_return, nulls in summary.json), one
still running (no summary.json, a last line being written); the overlay, the results table, and bad input (exit
status 2, one line naming the file, nothing written).

    /usr/bin/python3 test/scripts/test_plot_session.py     (or through nosetests)
"""
import csv
import importlib.util
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "scripts", "plot_session.py")
SESSION_PX = (1500, 1100)  # width, height of a session figure
TABLE_PX = (1000, 600)
COLUMNS = ("round,random_policy,rollouts,unstable_rollouts,dropped_samples,candidates,fallback,asked,answered,skipped,"
           "equal,false_labels,total_labels,survivors,densified,train_steps,loss,mean_disagreement,label_agreement,"
           "t_rollout,t_query,t_train,t_eval,t_round,eval_return,eval_pearson,eval_learned_reward").split(",")
TABLE_HEADER = "error,method,seeds,mean,std,oracle,fraction,pearson,wall_s"


def round_rows(n, truth=True, eval_every=10, extra=False):
    rows = []
    for r in range(n):
        evaluated = eval_every and (r + 1) % eval_every == 0
        row = {c: "0" for c in COLUMNS}
        row.update({
            "round": str(r), "random_policy": "1" if r < 5 else "0", "asked": "10", "answered": "10",
            "false_labels": "2" if truth else "", "total_labels": str(10 * (r + 1)),
            "survivors": str(max(4, 16 - r // 10)), "loss": "%.3f" % (5.0 / (r + 1)),
            "mean_disagreement": "%.4f" % (0.9 - 0.4 * r / n), "label_agreement": "%.4f" % (0.7 + 0.2 * r / n),
            "t_rollout": "%.3f" % (0.05 if r < 5 else 10 + r % 3), "t_train": "%.3f" % (0.01 * (r + 1)),
            "t_round": "11.0",
            "eval_return": "%.2f" % (100 + 2 * r) if evaluated and truth else "",
            "eval_pearson": "%.3f" % 0.8 if evaluated and truth else "",
            "eval_learned_reward": "%.3f" % (3 + 0.1 * r) if evaluated else "",
        })
        if extra:
            row["added_later"] = "x%d" % r
        rows.append(row)
    return rows


def write_rounds(directory, rows, partial_last_line=False):
    columns = list(COLUMNS) + ([c for c in rows[0] if c not in COLUMNS] if rows else [])
    with open(os.path.join(directory, "rounds.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        if partial_last_line:
            f.write("%d,0,1,0" % len(rows))  # a row being written: no newline yet


def write_summary(directory, truth=True, **kw):
    s = {"task": "walker" if truth else "myrobot", "method": "hsbc", "teacher": "flips:2" if truth else "human",
         "answerers": ["synthetic"], "ground_truth": truth, "gamma": 0.3, "seed": 1, "threads": 2, "members": 16,
         "batch_size": 10, "rounds": 151, "labels": 1510, "eval_rollouts": 4,
         "learned_return": 430.5 if truth else None, "learned_return_std": 3.0 if truth else None,
         "learned_reward_return": 12.5, "oracle_return": 479.5 if truth else None,
         "fraction_of_oracle": 0.898 if truth else None, "pearson": 0.81 if truth else None,
         "final_survivors": 6, "label_agreement": 0.88, "wall_seconds": 1234.5}
    s.update(kw)
    with open(os.path.join(directory, "summary.json"), "w") as f:
        json.dump(s, f, indent=2)


def png_size(path):
    """(width, height) from a PNG's IHDR chunk; fails the caller's assertion on anything that is not a PNG."""
    with open(path, "rb") as f:
        head = f.read(33)
    if len(head) < 33 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise AssertionError("%s is not a PNG file" % path)
    return struct.unpack(">II", head[16:24])


def load_module():
    spec = importlib.util.spec_from_file_location("plot_session", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def listing(top):
    return sorted(os.path.join(d, f) for d, _, files in os.walk(top) for f in files)


class PlotSessionTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="test_plot_session.")
        self.truth = self.session("walker_ref_e2_s1", round_rows(151, extra=True))
        write_summary(self.truth)
        self.notruth = self.session("myrobot_s1", round_rows(40, truth=False, eval_every=5))
        write_summary(self.notruth, truth=False, rounds=40)
        self.running = self.session("running", round_rows(12), partial_last_line=True)

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def session(self, name, rows, partial_last_line=False):
        d = os.path.join(self.tmp, name)
        os.makedirs(d)
        write_rounds(d, rows, partial_last_line)
        return d

    def run_script(self, *args, cwd=None):
        return subprocess.run([SCRIPT] + list(args), capture_output=True, text=True, cwd=cwd or self.tmp,
                              timeout=120)

    def assert_ok(self, p, quiet=False):
        self.assertEqual(p.returncode, 0, "stdout: %s\nstderr: %s" % (p.stdout, p.stderr))
        if quiet:
            self.assertEqual(p.stdout, "")

    def assert_png(self, path, size):
        self.assertTrue(os.path.isfile(path), "%s not written" % path)
        self.assertEqual(png_size(path), size)
        self.assertGreater(os.path.getsize(path), 20000, "%s: too small for a drawn figure" % path)

    def assert_bad(self, args, names, out=None, usage=False):
        """Exit status 2, one line on stderr naming the file `names` (a usage error: the usage, then that line),
        nothing new under the temporary folder."""
        before = listing(self.tmp)
        p = self.run_script(*args)
        self.assertEqual(p.returncode, 2, "stdout: %s\nstderr: %s" % (p.stdout, p.stderr))
        lines = p.stderr.strip().splitlines()
        if not usage:
            self.assertEqual(len(lines), 1, p.stderr)
        self.assertTrue(lines and lines[-1].startswith("plot_session.py: error: "), p.stderr)
        self.assertIn(names, lines[-1])
        self.assertEqual(p.stdout, "")
        self.assertEqual(listing(self.tmp), before, "bad input wrote files")
        if out:
            self.assertFalse(os.path.exists(out))
        return p.stderr

    # ---- one session

    def test_session_with_ground_truth_default_output(self):
        p = self.run_script(self.truth)
        self.assert_ok(p)
        out = os.path.join(self.truth, "learning_curve.png")
        self.assertEqual(p.stdout.strip(), out)
        self.assert_png(out, SESSION_PX)
        self.assertEqual(sorted(os.listdir(self.truth)), ["learning_curve.png", "rounds.csv", "summary.json"])

    def test_session_without_ground_truth(self):
        out = os.path.join(self.tmp, "notruth.png")
        p = self.run_script(self.notruth, "-o", out)
        self.assert_ok(p)
        self.assertEqual(p.stdout.strip(), out)
        self.assert_png(out, SESSION_PX)
        self.assertFalse(os.path.exists(os.path.join(self.notruth, "learning_curve.png")))

    def test_running_session_quiet_and_growing(self):
        out = os.path.join(self.running, "learning_curve.png")
        self.assert_ok(self.run_script("--quiet", self.running), quiet=True)
        self.assert_png(out, SESSION_PX)
        write_rounds(self.running, round_rows(30))  # the session went on
        os.utime(out, (0, 0))
        self.assert_ok(self.run_script(self.running, "--quiet"), quiet=True)
        self.assert_png(out, SESSION_PX)
        self.assertGreater(os.path.getmtime(out), 0, "not written again")

    def test_151_rounds_fast(self):
        # the budget is < 2 s on an idle machine; this bound only catches something pathological on a loaded one
        t0 = time.monotonic()
        self.assert_ok(self.run_script(self.truth, "-o", os.path.join(self.tmp, "t.png"), "--quiet"), quiet=True)
        self.assertLess(time.monotonic() - t0, 15.0)

    # ---- several sessions

    def test_overlay_with_labels(self):
        out = os.path.join(self.tmp, "cmp.png")
        p = self.run_script(self.truth, self.notruth, self.running, "--label", "ref", "own robot", "live", "-o", out)
        self.assert_ok(p)
        self.assertEqual(p.stdout.strip(), out)
        self.assert_png(out, SESSION_PX)
        for d in (self.truth, self.notruth, self.running):
            self.assertFalse(os.path.exists(os.path.join(d, "learning_curve.png")))

    def test_overlay_default_output_in_working_directory(self):
        cwd = os.path.join(self.tmp, "cwd")
        os.makedirs(cwd)
        self.assert_ok(self.run_script(self.truth, self.notruth, "--quiet", cwd=cwd), quiet=True)
        self.assert_png(os.path.join(cwd, "comparison.png"), SESSION_PX)

    def test_overlay_label_count_must_match(self):
        out = os.path.join(self.tmp, "cmp.png")
        self.assert_bad([self.truth, self.notruth, "--label", "one", "-o", out], "--label", out, usage=True)

    # ---- the results table

    def test_table(self):
        table = os.path.join(self.tmp, "cartpole_table.csv")
        with open(table, "w") as f:
            f.write(TABLE_HEADER + "\n")
            for e in (0, 10, 20, 30):
                for m, mean in (("hsbc-ref", 140 - e), ("hsbc-0.3", 135 - e), ("bt", 143 - 3 * e)):
                    f.write("%d,%s,5,%.1f,%.1f,148.6,%.3f,0.9,%.0f\n" % (e, m, mean, 4 + e / 5, mean / 148.6, 300))
            f.write("40,bt,5,50,,,0.34,,\n")  # no oracle, no std: the fraction column, no error bar
        p = self.run_script("--table", table)
        self.assert_ok(p)
        out = os.path.join(self.tmp, "cartpole_table.png")
        self.assertEqual(p.stdout.strip(), out)
        self.assert_png(out, TABLE_PX)
        other = os.path.join(self.tmp, "other.png")
        self.assert_ok(self.run_script("--table", table, "-o", other, "--quiet"), quiet=True)
        self.assert_png(other, TABLE_PX)

    def test_table_bars_in_the_order_given(self):
        table = os.path.join(self.tmp, "t_table.csv")
        with open(table, "w") as f:  # hsbc-0.3 first appears at 20 %, after bt and rime
            f.write(TABLE_HEADER + "\n0,hsbc-auto,10,146,7,149,0.98,0.9,400\n0,bt,5,147,10,149,0.99,0.9,500\n"
                    "0,rime,5,160,2,149,1.08,0.9,200\n20,hsbc-0.3,5,135,18,149,0.91,0.9,800\n")
        module = load_module()
        rows = module.read_table(table)
        self.assertEqual(module.bar_order(rows), ["hsbc-auto", "bt", "rime", "hsbc-0.3"])
        self.assertEqual(module.bar_order(rows, ["hsbc-auto", "hsbc-0.3", "hsbc-ref", "bt", "rime"]),
                         ["hsbc-auto", "hsbc-0.3", "bt", "rime"])
        self.assertEqual(module.bar_order(rows, ["rime"]), ["rime", "hsbc-auto", "bt", "hsbc-0.3"])
        plain, ordered = os.path.join(self.tmp, "plain.png"), os.path.join(self.tmp, "ordered.png")
        self.assert_ok(self.run_script("--table", table, "-o", plain, "--quiet"), quiet=True)
        self.assert_ok(self.run_script("--table", table, "-o", ordered, "--quiet", "--methods", "hsbc-0.3,bt"), quiet=True)
        self.assert_png(ordered, TABLE_PX)
        with open(plain, "rb") as a, open(ordered, "rb") as b:
            self.assertNotEqual(a.read(), b.read(), "--methods changed nothing")
        self.assert_bad([self.truth, "--methods", "bt"], "--methods", usage=True)

    def test_table_with_the_papers_values(self):
        table = os.path.join(self.tmp, "walker_table.csv")
        with open(table, "w") as f:
            f.write(TABLE_HEADER + "\n0,hsbc-ref,5,414.6,33.6,473.7,0.875,0.7,867\n0,bt,5,450.9,12.8,473.7,0.952,0.8,700\n"
                    "30,hsbc-ref,5,373.4,34.0,473.7,0.788,0.6,900\n")
        plain, marked = os.path.join(self.tmp, "plain.png"), os.path.join(self.tmp, "marked.png")
        self.assert_ok(self.run_script("--table", table, "-o", plain, "--quiet"), quiet=True)
        # a paper value for a bar that is not in the table (bt at 30 %) is left out, not an error
        self.assert_ok(self.run_script("--table", table, "-o", marked, "--paper", "hsbc-ref:0=0.97", "--paper",
                                       "bt:0=0.94", "--paper", "hsbc-ref:30=0.88", "--paper", "bt:30=0.59"))
        self.assert_png(marked, TABLE_PX)
        with open(plain, "rb") as a, open(marked, "rb") as b:
            self.assertNotEqual(a.read(), b.read(), "the paper's markers are drawn")
        self.assertEqual(load_module().parse_paper(["hsbc-ref:20=0.88", "bt:0=0.94"]),
                         {("hsbc-ref", 20.0): 0.88, ("bt", 0.0): 0.94})
        for bad in ("hsbc-ref:20", "hsbc-ref=0.88", ":20=0.9", "bt:x=0.9", "bt:20=-1", "bt:20=nan"):
            out = os.path.join(self.tmp, "bad.png")
            self.assertIn(bad, self.assert_bad(["--table", table, "-o", out, "--paper", bad], "--paper", out))
        self.assert_bad([self.truth, "--paper", "bt:0=0.9"], "--paper", usage=True)

    def test_bad_table(self):
        table = os.path.join(self.tmp, "bad_table.csv")
        with open(table, "w") as f:
            f.write(TABLE_HEADER + "\n0,bt,5,abc,1,148.6,0.9,0.9,3\n")
        self.assertIn("line 2", self.assert_bad(["--table", table], table, table[:-4] + ".png"))
        with open(table, "w") as f:
            f.write("error,method,seeds\n0,bt,5\n")
        self.assert_bad(["--table", table], table, table[:-4] + ".png")
        self.assert_bad(["--table", os.path.join(self.tmp, "none.csv")], os.path.join(self.tmp, "none.csv"))

    # ---- bad sessions

    def test_not_a_session(self):
        d = os.path.join(self.tmp, "empty_dir")
        os.makedirs(d)
        self.assert_bad([d], os.path.join(d, "rounds.csv"), os.path.join(d, "learning_curve.png"))
        self.assert_bad([os.path.join(self.tmp, "missing")], os.path.join(self.tmp, "missing"))

    def test_empty_and_header_only_rounds(self):
        rounds = os.path.join(self.running, "rounds.csv")
        out = os.path.join(self.running, "learning_curve.png")
        open(rounds, "w").close()
        self.assert_bad([self.running], rounds, out)
        write_rounds(self.running, [])
        self.assert_bad([self.running], rounds, out)

    def test_malformed_rows(self):
        rounds = os.path.join(self.running, "rounds.csv")
        out = os.path.join(self.running, "learning_curve.png")
        rows = round_rows(12)
        rows[5]["survivors"] = "many"
        write_rounds(self.running, rows)
        self.assertIn("line 7", self.assert_bad([self.running], rounds, out))
        write_rounds(self.running, round_rows(12))
        with open(rounds, "a") as f:  # a complete line with too few fields
            f.write("12,0,1\n")
        self.assertIn("line 14", self.assert_bad([self.running], rounds, out))
        write_rounds(self.running, round_rows(12))
        with open(rounds, "a") as f:
            f.write(",".join(["1"] * (len(COLUMNS) + 2)) + "\n")
        self.assert_bad([self.running], rounds, out)

    def test_missing_required_column(self):
        rounds = os.path.join(self.running, "rounds.csv")
        with open(rounds, "w") as f:
            f.write("round,loss\n0,1.0\n")
        self.assertIn("survivors", self.assert_bad([self.running], rounds))

    def test_malformed_summary(self):
        summary = os.path.join(self.truth, "summary.json")
        with open(summary, "w") as f:
            f.write('{"task": "walker", ')
        self.assert_bad([self.truth], summary, os.path.join(self.truth, "learning_curve.png"))

    def test_output_in_a_missing_directory(self):
        missing = os.path.join(self.tmp, "no_such_dir")
        self.assert_bad([self.truth, "-o", os.path.join(missing, "x.png")], missing)
        self.assert_bad([self.truth, "-o", self.notruth], self.notruth)  # a directory is no output file

    def test_one_bad_session_in_an_overlay_writes_nothing(self):
        d = os.path.join(self.tmp, "not_a_session")
        os.makedirs(d)
        out = os.path.join(self.tmp, "cmp.png")
        self.assert_bad([self.truth, d, "-o", out], os.path.join(d, "rounds.csv"), out)

    # ---- parsing, directly

    def test_parsing(self):
        m = load_module()
        truth = m.Session(self.truth, None)
        r = truth.rounds
        self.assertEqual(len(r["round"]), 151)
        self.assertEqual(r["round"][-1], 150.0)
        self.assertNotIn("added_later", r)
        self.assertEqual(r["eval_return"][9], 118.0)
        self.assertTrue(math.isnan(r["eval_return"][8]))
        self.assertEqual(truth.members, 16)
        self.assertIn("walker, hsbc, gamma 0.3, teacher flips:2, seed 1", truth.title())

        notruth = m.Session(self.notruth, "mine")
        self.assertEqual(notruth.label, "mine")
        self.assertTrue(all(math.isnan(v) for v in notruth.rounds["false_labels"]))
        self.assertTrue(all(math.isnan(v) for v in notruth.rounds["eval_return"]))
        self.assertTrue(math.isnan(m.number(notruth.summary["oracle_return"])))

        running = m.Session(self.running, None)
        self.assertIsNone(running.summary)
        self.assertEqual(len(running.rounds["round"]), 12)  # the last line, being written, left out
        self.assertEqual(running.members, 16)  # no summary: the most survivors
        self.assertIn("running", running.title())
        self.assertIn("running: 12 rounds", running.title())

    def test_table_parsing_keeps_a_last_line_without_newline(self):
        table = os.path.join(self.tmp, "t_table.csv")
        with open(table, "w") as f:
            f.write(TABLE_HEADER + "\n0,bt,5,140,3,148.6,0.94,0.9,300\n10,bt,5,100,,148.6,,,")
        rows = load_module().read_table(table)
        self.assertEqual([(r["error"], r["method"], r["mean"]) for r in rows], [(0, "bt", 140), (10, "bt", 100)])
        self.assertTrue(math.isnan(rows[1]["std"]))

    def test_running_session_settings_from_log(self):
        with open(os.path.join(self.running, "session.log"), "w") as f:
            f.write("hsbc_session: no checkpoint in 'x': starting from the first round in 0.023s\n"
                    "hsbc_session: task=walker method=bt teacher=flips:1 gamma=0.2 seed=3 rounds=121 M=20 N=10\n")
        s = load_module().Session(self.running, None)
        self.assertEqual(s.members, 20)
        self.assertTrue(s.title().startswith("walker, bt, gamma 0.2, teacher flips:1, seed 3"), s.title())


if __name__ == "__main__":
    unittest.main()
