#!/usr/bin/python3
"""scripts/respawn_node.py, the launch files' launch-prefix, with small shell commands standing in for nodes: a node
killed by a signal is started again with HSBC_RESPAWN set, one that ends by itself is not, its exit status comes
through, a stopping signal is passed on and not answered by a restart, and a node that keeps dying is given up on.

    /usr/bin/python3 test/scripts/test_respawn_node.py     (or through nosetests)
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "scripts", "respawn_node.py")


def wrap(node_sh, *opts, timeout=30):
    r = subprocess.run([sys.executable, SCRIPT, "--delay", "0.1", *opts, "--", "bash", "-c", node_sh, "node",
                        "__name:=fake"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
    return r.returncode, r.stdout, r.stderr


class RespawnNode(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="hsbc_respawn_")
        self.runs = os.path.join(self.dir, "runs")

    def test_a_killed_node_is_started_again_and_told_so(self):
        # killed by SIGKILL on its first two runs, then it ends by itself with status 0
        node = ('echo "run ${HSBC_RESPAWN:-0}" >> %s; [ "${HSBC_RESPAWN:-0}" -ge 2 ] && exit 0; kill -9 $$'
                % self.runs)
        rc, _, err = wrap(node)
        self.assertEqual(rc, 0, err)
        with open(self.runs) as f:
            self.assertEqual(f.read().split("\n")[:3], ["run 0", "run 1", "run 2"])
        self.assertIn("[respawn] fake died by SIGKILL; starting it again", err)
        self.assertEqual(err.count("starting it again"), 2, err)

    def test_an_exit_status_comes_through_without_a_restart(self):
        rc, _, err = wrap('echo run >> %s; exit 3' % self.runs)
        self.assertEqual(rc, 3)
        with open(self.runs) as f:
            self.assertEqual(f.read(), "run\n")  # a node that refuses its settings is not started again
        self.assertNotIn("starting it again", err)

    def test_a_node_that_keeps_dying_is_given_up_on(self):
        rc, _, err = wrap('echo run >> %s; kill -SEGV $$' % self.runs, "--max-restarts", "3")
        self.assertEqual(rc, 128 + signal.SIGSEGV)
        with open(self.runs) as f:
            self.assertEqual(len(f.read().split()), 4)  # the first run and 3 restarts
        self.assertIn("not starting it again (3 restarts)", err)
        # dying within 5 s of its start 5 times in a row is a crash loop, whatever --max-restarts says
        os.remove(self.runs)
        rc, _, err = wrap('echo run >> %s; kill -ABRT $$' % self.runs, "--max-restarts", "50")
        self.assertEqual(rc, 128 + signal.SIGABRT)
        with open(self.runs) as f:
            self.assertEqual(len(f.read().split()), 5)
        self.assertIn("5 quick deaths in a row", err)

    def test_a_stopping_signal_is_passed_on_and_not_answered_by_a_restart(self):
        # the node writes its pid, then waits; on SIGTERM it records the signal and ends with status 7
        node = ('trap "echo got-term >> %s; exit 7" TERM; echo $$ > %s/pid; while true; do sleep 0.05; done'
                % (self.runs, self.dir))
        p = subprocess.Popen([sys.executable, SCRIPT, "--", "bash", "-c", node], stderr=subprocess.PIPE, text=True)
        t0 = time.time()
        while not os.path.exists(os.path.join(self.dir, "pid")):
            self.assertLess(time.time() - t0, 20, "the node did not start")
            time.sleep(0.05)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=20)
        rc = p.returncode
        self.assertEqual(rc, 7, err)
        with open(self.runs) as f:
            self.assertEqual(f.read(), "got-term\n")
        self.assertNotIn("starting it again", err)

    def test_no_command_is_a_usage_error(self):
        r = subprocess.run([sys.executable, SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.assertEqual(r.returncode, 2)
        self.assertIn("no command to run", r.stderr)


if __name__ == "__main__":
    unittest.main()
