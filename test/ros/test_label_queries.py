#!/usr/bin/env python3
"""rostest: scripts/label_queries.py driven through its standard input answers queries that reach the dataset,
marked with the person's name; bad keys are refused and the query asked again; the script survives the
preference server restarting."""
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rospkg
import rospy
import rostest
from hsbc_testing import answers, submit_tiny_queries, wait_for

PKG = "hsbc_alignment"


def start_server(dataset):
    return subprocess.Popen(["rosrun", PKG, "preference_server", "__name:=preference_server", "_dataset:=" + dataset],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


class LabelQueries(unittest.TestCase):
    def test_answers_reach_the_dataset_bad_keys_are_refused_and_a_server_restart_is_survived(self):
        d = tempfile.mkdtemp(prefix="hsbc_label_")
        dataset = os.path.join(d, "preferences.log")
        server = start_server(dataset)
        res = submit_tiny_queries(3, 0, 1.0)
        self.assertTrue(res.success, res.message)

        script = os.path.join(rospkg.RosPack().get_path(PKG), "scripts", "label_queries.py")
        p = subprocess.Popen([sys.executable, script, "--name", "alice", "--no-clips"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(p.stdout), daemon=True)
        reader.start()
        try:
            p.stdin.write("x\n\n1\n")  # two bad inputs, then FIRST for query 0
            p.stdin.flush()
            wait_for(lambda: len(answers(dataset)) == 1, 30, "the first answer")
            server.send_signal(signal.SIGINT)
            server.wait(timeout=30)
            p.stdin.write("2\n")  # answered while the server is away: sent once it is back
            p.stdin.flush()
            time.sleep(1.5)
            server = start_server(dataset)  # reopens the dataset: queries 1 and 2 are pending again
            wait_for(lambda: len(answers(dataset)) == 2, 30, "the answer sent across the restart")
            p.stdin.write("e\n")
            p.stdin.flush()
            wait_for(lambda: len(answers(dataset)) == 3, 30, "the third answer")
            p.stdin.close()
            self.assertEqual(p.wait(timeout=30), 0)
        finally:
            if p.poll() is None:
                p.kill()
            server.send_signal(signal.SIGINT)
            server.wait(timeout=30)
        reader.join(timeout=5)
        out = "".join(lines)
        self.assertEqual(answers(dataset), [(0, "FIRST", "alice"), (1, "SECOND", "alice"), (2, "EQUAL", "alice")], out)
        self.assertEqual(out.count("is not an answer"), 2, out)
        self.assertIn("is not answering", out)
        self.assertIn("query 0 (round 0", out)
        self.assertIn("3 pending, 0 answered by alice", out)
        self.assertIn("recorded: equal", out)

    def run_script(self, args, stdin_text, timeout):
        script = os.path.join(rospkg.RosPack().get_path(PKG), "scripts", "label_queries.py")
        p = subprocess.Popen([sys.executable, script, "--name", "bob", "--no-clips"] + args, stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out, _ = p.communicate(stdin_text, timeout=timeout)
        finally:
            if p.poll() is None:
                p.kill()
        return p.returncode, out

    def test_while_the_server_is_away_q_quits_and_a_session_gone_for_good_ends_it(self):
        # no server under this name, no learner: q quits at once; typed nothing, the script ends after --gone s
        rc, out = self.run_script(["--server", "/nobody_here", "--session-status", "", "--gone", "60"], "q\n", 20)
        self.assertEqual(rc, 0, out)
        self.assertIn("waiting for it (q quits)", out)
        self.assertNotIn("has ended", out)
        t0 = time.monotonic()
        p_out = self.run_script(["--server", "/nobody_here", "--session-status", "", "--gone", "2"], None, 30)
        self.assertEqual(p_out[0], 0, p_out[1])
        self.assertIn("the session has ended", p_out[1])
        self.assertLess(time.monotonic() - t0, 25)


if __name__ == "__main__":
    rospy.init_node("test_label_queries")
    rostest.rosrun(PKG, "label_queries_checks", LabelQueries)
