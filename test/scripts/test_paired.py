#!/usr/bin/python3
"""bench/paired.py: two session trees compared seed by seed (only settings and seeds both finished), and a missing
tree refused with exit status 2 naming it.

    /usr/bin/python3 test/scripts/test_paired.py     (or through nosetests)
"""
import json
import os
import shutil
import subprocess
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "bench", "paired.py")


def session(tree, name, seed, ret, finished=True):
    d = os.path.join(tree, "cartpole", name, "seed%d" % seed)
    os.makedirs(d)
    if finished:
        with open(os.path.join(d, "summary.json"), "w") as f:
            json.dump({"learned_return": ret}, f)


class Paired(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="hsbc_paired_")
        self.a, self.b = os.path.join(self.tmp, "a"), os.path.join(self.tmp, "b")
        for s, ra, rb in ((1, 100.0, 130.0), (2, 120.0, 110.0), (3, 90.0, 150.0)):
            session(self.a, "hsbc_gauto_e1", s, ra)
            session(self.b, "hsbc_gauto_e1", s, rb, finished=s != 3)  # seed 3 unfinished in B: left out
        session(self.a, "hsbc_gauto_e1", 4, 80.0)  # only in A: left out
        session(self.a, "bt_e0", 1, 140.0)  # settings only A has: no row
        session(self.b, "hsbc_gauto_e3", 1, 30.0)

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_rows_of_the_seeds_both_finished(self):
        r = subprocess.run([SCRIPT, self.a, self.b, "--name-a", "old", "--name-b", "new"], capture_output=True,
                           text=True, timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        lines = r.stdout.strip().splitlines()
        self.assertIn("new minus old", lines[0])
        self.assertEqual(lines[2:], ["| hsbc_gauto_e1 | 1 2 | 100 120 | 130 110 | +30 -10 | +10.0 |"])

    def test_a_missing_tree_is_named(self):
        missing = os.path.join(self.tmp, "none")
        r = subprocess.run([SCRIPT, self.a, missing], capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 2)
        self.assertIn(os.path.join(missing, "cartpole"), r.stderr)
        self.assertEqual(r.stdout, "")


if __name__ == "__main__":
    unittest.main()
