#!/usr/bin/python3
"""bench/faults.py once per node and for the master: each killed with SIGKILL at a seeded moment of a short
session that run_session.sh runs with a master of its own. Each session must end by itself, exit status 0, with
the uninterrupted session's ensemble and labels byte for byte, no answer lost and no query asked twice (the
figures for many kills: bench/results/reliability.md). Needs the build (HSBC_NO_SETUP=1); about 4 minutes.

    /usr/bin/python3 test/scripts/test_faults.py     (or through nosetests)
"""
import csv
import os
import shutil
import subprocess
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class Faults(unittest.TestCase):
    def test_every_node_and_the_master_come_back_and_the_session_ends_as_if_uninterrupted(self):
        work = tempfile.mkdtemp(prefix="hsbc_faults_test_")
        out = os.path.join(work, "faults.md")
        r = subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "bench", "faults.py"), "--kills", "1", "--rounds",
                            "8", "--seed", "5", "--port", "11791", "--timeout", "180", "--work", work, "--out", out,
                            "--targets", "learner,preference_server,planner_1,synthetic_teacher,master"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=1500)
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        with open(os.path.splitext(out)[0] + ".csv") as f:
            rows = list(csv.DictReader(f))
        self.assertEqual([x["target"] for x in rows],
                         ["learner", "preference_server", "planner_1", "synthetic_teacher", "master"])
        for x in rows:
            self.assertEqual(x["outcome"], "same", "%s\n%s" % (x, r.stdout[-3000:]))
            self.assertNotEqual(x["killed_at_s"], "", x)
            self.assertGreaterEqual(int(x["restarts"]), 1, x)  # it did come back (not merely outlived)
            self.assertEqual(x["answers_lost"], "0", x)
            self.assertEqual(x["asked_twice"], "0", x)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    unittest.main()
