#!/usr/bin/python3
"""bench/table.py with a stand-in for hsbc_session: a session is kept in the tracked tree (--keep) as soon as it
finishes, so one that finished before a later session failed (or the run was stopped) is not run again from a new
checkout; sessions kept there count as finished and are not run; the table is built from them, and names the
evaluation their summaries name, or warns when they differ; a finished session of other settings than the command's
is refused, not reused.

    /usr/bin/python3 test/scripts/test_table.py     (or through nosetests)
"""
import json
import os
import shutil
import stat
import subprocess
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "bench", "table.py")

# Writes a finished session's files into output_dir, or fails for seed=2; logs each call beside itself. With
# --print-settings it prints the settings that its summary.json records and the evaluation's keys among them
# (FAKE_EVALUATION_SETTINGS, comma-separated; "none": as a build that does not name them), and runs nothing.
FAKE = r'''#!/usr/bin/python3
import json, os, sys
args = dict(a.split("=", 1) for a in sys.argv[1:] if "=" in a)
settings = {"seed": args["seed"], "hsbc.max_steps": args.get("hsbc.max_steps", "500"),
            "task.eval_mppi.samples": args.get("task_overrides.eval_mppi.samples", "512")}
if "--print-settings" in sys.argv:
    printed = {"build": "fake", "settings": settings}
    evaluation = os.environ.get("FAKE_EVALUATION_SETTINGS", "task.eval_mppi.samples")
    if evaluation != "none":
        printed["evaluation_settings"] = evaluation.split(",")
    print(json.dumps(printed))
    sys.exit(0)
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "calls.log"), "a") as log:
    log.write(args["seed"] + "\n")
if args["seed"] == "2":
    sys.exit(1)
out = args["output_dir"]
with open(os.path.join(out, "rounds.csv"), "w") as f:
    f.write("round,t_rollout,t_query,t_train,t_round\n0,1.0,0.1,0.5,2.0\n")
with open(os.path.join(out, "summary.json"), "w") as f:
    json.dump({"learned_return": 100.0 + int(args["seed"]), "oracle_return": 150.0, "fraction_of_oracle": 0.7,
               "pearson": 0.9, "wall_seconds": 3.0, "threads": 1,
               "evaluation": {"method": "mppi", "samples": int(args.get("task_overrides.eval_mppi.samples", 512)),
                              "horizon": 25, "sigma": 0.75, "lambda": 0.01, "samples_per_chunk": 16, "length": 200,
                              "oracle": True}, "build": "fake", "settings": settings}, f)
'''


class Table(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="hsbc_table_")
        self.exe = os.path.join(self.tmp, "fake_session")
        with open(self.exe, "w") as f:
            f.write(FAKE)
        os.chmod(self.exe, os.stat(self.exe).st_mode | stat.S_IEXEC)
        self.sessions, self.keep = os.path.join(self.tmp, "out"), os.path.join(self.tmp, "kept")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def table(self, seeds, more=(), evaluation_settings=None):
        env = dict(os.environ)
        if evaluation_settings is not None:
            env["FAKE_EVALUATION_SETTINGS"] = evaluation_settings
        return subprocess.run([SCRIPT, "--task", "cartpole", "--errors", "20", "--methods", "bt", "--seeds", seeds,
                               "--exe", self.exe, "--sessions", self.sessions, "--keep", self.keep,
                               "--out", os.path.join(self.tmp, "t.md")] + list(more),
                              capture_output=True, text=True, timeout=120, env=env)

    def report(self):
        with open(os.path.join(self.tmp, "t.md"), encoding="utf-8") as f:
            return f.read()

    def calls(self):
        with open(os.path.join(self.tmp, "calls.log")) as f:
            return f.read().split()

    def edit_summary(self, seed, edit):
        """Rewrites a finished session's summary.json through edit(summary), e.g. as an earlier build wrote it."""
        path = os.path.join(self.sessions, "cartpole", "bt_e2", "seed%d" % seed, "summary.json")
        with open(path) as f:
            summary = json.load(f)
        edit(summary)
        with open(path, "w") as f:
            json.dump(summary, f)

    def test_a_finished_session_is_kept_before_a_later_one_fails(self):
        r = self.table("1,2")
        self.assertNotEqual(r.returncode, 0, "the failed session must fail the run")
        self.assertIn("session failed", r.stderr)
        kept = os.path.join(self.keep, "cartpole", "bt_e2", "seed1")
        with open(os.path.join(kept, "summary.json")) as f:
            self.assertEqual(json.load(f)["learned_return"], 101.0)
        self.assertTrue(os.path.exists(os.path.join(kept, "rounds.csv")))
        self.assertFalse(os.path.exists(os.path.join(self.keep, "cartpole", "bt_e2", "seed2")))

    def test_kept_sessions_count_as_finished_in_a_new_checkout(self):
        self.assertEqual(self.table("1").returncode, 0)
        shutil.rmtree(self.sessions)  # a new checkout: bench/out is gone, the tracked tree is not
        r = self.table("1,3")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.calls(), ["1", "3"], "the kept seed 1 was run again")
        row = [l for l in self.report().splitlines() if l.startswith("| 20 % |")]
        self.assertEqual(len(row), 1)
        self.assertIn("| 2 | 102.0 ± 1.4 | 101 103 |", row[0])

    def test_the_report_names_the_sessions_not_run_yet(self):
        self.assertEqual(self.table("1").returncode, 0)
        self.assertNotIn("Not run yet", self.report())
        r = self.table("1,3,4,6", ["--report-only"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("**Not run yet** (3 sessions): BT (PEBBLE), 20 %: seeds 3-4, 6.", self.report())
        self.assertIn("Not run yet", r.stdout)
        r = self.table("1", ["--report-only", "--methods", "bt,rime"])  # a row with no session at all
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("**Not run yet** (1 session): RIME, 20 %: seed 1.", self.report())
        self.assertEqual(self.calls(), ["1"], "--report-only ran a session")

    def test_a_method_can_have_its_own_seeds(self):
        r = self.table("1", ["--methods", "bt,hsbc-0.3", "--seeds-of", "bt=3-4"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(self.calls()), ["1", "3", "4"])  # hsbc-0.3 seed 1, bt seeds 3 and 4
        rows = [l for l in self.report().splitlines() if l.startswith("| 20 % |")]
        self.assertEqual(len(rows), 2)
        self.assertIn("| BT (PEBBLE) | 2 | 103.5 ± 0.7 | 103 104 |", rows[0])
        self.assertIn("--seeds 1 --seeds-of bt=3-4", self.report())
        self.assertNotIn("Not run yet", self.report())
        for bad in ("bt", "bt=", "rime=1-5", "bt=x"):
            r = self.table("1", ["--seeds-of", bad, "--report-only"])
            self.assertNotEqual(r.returncode, 0, bad)
            self.assertIn("--seeds-of", r.stderr)

    def test_a_session_two_methods_share_runs_and_counts_once(self):
        both = ["--methods", "hsbc-ref,hsbc-0.3"]  # at 20 %: both gamma 0.3, one session a seed
        self.assertEqual(self.table("1", both).returncode, 0)
        r = self.table("1,3", both + ["--set", "task_overrides.eval_mppi.samples=64"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.calls(), ["1", "3"])
        self.assertIn("MPPI 512/25/0.75 on the ensemble mean, 200 steps (1 session); "
                      "MPPI 64/25/0.75 on the ensemble mean, 200 steps (1 session)", self.report())
        r = self.table("1,3-4,6", both + ["--report-only"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("**Not run yet** (2 sessions): HSBC, reference threshold (gamma (E+1)/10) = HSBC, gamma 0.3, "
                      "20 %: seeds 4, 6.", self.report())

    def test_the_chart_draws_bars_in_the_order_of_methods(self):
        # bt has rows at 0 and 20 %, rime at 20 % only, so the CSV lists bt first whatever --methods says
        self.assertEqual(self.table("1", ["--errors", "0"]).returncode, 0)
        self.assertEqual(self.table("1", ["--methods", "rime"]).returncode, 0)
        charts = {}
        for order in ("bt,rime", "rime,bt"):
            r = self.table("1", ["--errors", "0,20", "--methods", order, "--report-only"])
            self.assertEqual(r.returncode, 0, r.stderr)
            with open(os.path.join(self.tmp, "t.png"), "rb") as f:
                charts[order] = f.read()
        self.assertTrue(charts["bt,rime"].startswith(b"\x89PNG"))
        self.assertNotEqual(charts["bt,rime"], charts["rime,bt"], "the chart ignores the order of --methods")

    def test_a_method_or_seed_named_twice(self):
        r = self.table("1,1")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.calls(), ["1"])
        self.assertIn("| BT (PEBBLE) | 1 | 101.0 ± 0.0 | 101 |", self.report())
        r = self.table("1", ["--methods", "bt,bt", "--report-only"])
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("more than once", r.stderr)
        r = self.table("1", ["--seeds-of", "bt=1", "--seeds-of", "bt=2", "--report-only"])
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("--seeds-of names bt more than once", r.stderr)

    def test_the_table_names_its_sessions_evaluation_and_warns_when_they_differ(self):
        self.assertEqual(self.table("1").returncode, 0)
        self.assertIn("final evaluation: MPPI 512/25/0.75 on the ensemble mean, 200 steps,", self.report())
        self.assertNotIn("EVALUATED DIFFERENTLY", self.report())
        r = self.table("1,3", ["--set", "task_overrides.eval_mppi.samples=64"])  # seed 1 reused, seed 3 with 64
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("not all evaluated the same way", r.stderr)
        self.assertIn("SESSIONS EVALUATED DIFFERENTLY: MPPI 512/25/0.75 on the ensemble mean, 200 steps (1 session); "
                      "MPPI 64/25/0.75 on the ensemble mean, 200 steps (1 session)", self.report())

    def test_sessions_that_do_not_name_their_evaluation_are_marked_and_count_as_another(self):
        self.assertEqual(self.table("1,3").returncode, 0)
        def edit(summary):
            del summary["evaluation"]  # as an earlier build wrote it
        self.edit_summary(3, edit)
        r = self.table("1,3", ["--set", "task_overrides.eval_mppi.samples=64", "--report-only"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("not all evaluated the same way", r.stderr)
        self.assertIn("MPPI 64/25/0.75 on the ensemble mean, 200 steps (as the task file gives it: the sessions' "
                      "summary.json does not name it) (1 session)", self.report())
        self.assertIn("MPPI 512/25/0.75 on the ensemble mean, 200 steps (1 session)", self.report())

    def test_sessions_that_do_not_name_the_task_files_evaluation_count_with_those_that_do(self):
        self.assertEqual(self.table("1,3").returncode, 0)
        def edit(summary):
            del summary["evaluation"]  # as an earlier build wrote it, which ran the task file's evaluation
        self.edit_summary(3, edit)
        r = self.table("1,3", ["--report-only"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertNotIn("not all evaluated the same way", r.stderr)
        self.assertNotIn("EVALUATED DIFFERENTLY", self.report())
        self.assertIn("final evaluation: MPPI 512/25/0.75 on the ensemble mean, 200 steps (1 of the 2 sessions: "
                      "their summary.json does not name it; the task file gives the same),", self.report())

    def test_a_finished_session_of_other_settings_is_refused_and_kept(self):
        self.assertEqual(self.table("1").returncode, 0)
        r = self.table("1,3", ["--set", "hsbc.max_steps=1500"])  # seed 1 was run with 500
        self.assertNotEqual(r.returncode, 0, "a session of other settings was mixed into the row")
        self.assertIn("other settings", r.stderr)
        self.assertIn(os.path.join("bt_e2", "seed1") + ": hsbc.max_steps: 500 there, 1500 now", r.stderr)
        self.assertEqual(self.calls(), ["1"], "a session was run although the table was refused")
        self.assertTrue(os.path.exists(os.path.join(self.sessions, "cartpole", "bt_e2", "seed1", "summary.json")))
        r = self.table("1,3", ["--set", "hsbc.max_steps=1500", "--report-only"])  # the report is not built either
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("other settings", r.stderr)
        r = self.table("1,3", ["--set", "hsbc.max_steps=500"])  # the same settings, named: reused, seed 3 run
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.calls(), ["1", "3"])

    def test_the_build_names_the_evaluation_settings_that_may_differ(self):
        self.assertEqual(self.table("1").returncode, 0)
        # a build that counted hsbc.max_steps among the evaluation's settings: seed 1 is reused, not refused
        r = self.table("1", ["--set", "hsbc.max_steps=1500"], "task.eval_mppi.samples,hsbc.max_steps")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.calls(), ["1"])
        # and one that does not count the evaluation's samples: another sample count is another setting
        r = self.table("1", ["--set", "task_overrides.eval_mppi.samples=64"], "")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("task.eval_mppi.samples: 512 there, 64 now", r.stderr)
        # a build that names none (before --print-settings did): the evaluation settings as they were then
        r = self.table("1", ["--set", "task_overrides.eval_mppi.samples=64", "--report-only"], "none")
        self.assertEqual(r.returncode, 0, r.stderr)
        r = self.table("1", ["--set", "hsbc.max_steps=1500", "--report-only"], "none")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("hsbc.max_steps: 500 there, 1500 now", r.stderr)

    def test_sessions_that_do_not_record_their_settings_are_reused_with_a_note(self):
        self.assertEqual(self.table("1").returncode, 0)
        def edit(summary):
            del summary["settings"]  # as an earlier build wrote it
        self.edit_summary(1, edit)
        r = self.table("1", ["--set", "hsbc.max_steps=1500"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("settings of 1 finished session was not checked", r.stderr)
        self.assertEqual(self.calls(), ["1"])

    def test_a_setting_only_one_build_knows_is_named_and_not_compared(self):
        self.assertEqual(self.table("1").returncode, 0)
        def edit(summary):
            del summary["settings"]["hsbc.max_steps"]  # a build before that setting, with one retired since
            summary["settings"]["hsbc.old_knob"] = "7"
        self.edit_summary(1, edit)
        r = self.table("1", ["--set", "hsbc.max_steps=1500"])
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("not both, not compared: hsbc.max_steps, hsbc.old_knob", r.stderr)
        self.assertEqual(self.calls(), ["1"])


if __name__ == "__main__":
    unittest.main()
