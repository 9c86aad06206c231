#!/usr/bin/env python3
"""The README's commands, run through a shell as written (see readme_commands.test)."""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rospy
import rostest
from hsbc_alignment.msg import LearningStatus
from hsbc_alignment.srv import AnswerQuery, ListPending

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from hsbc_testing import answers  # noqa: E402

# a short cart-pole session: 2 rounds of random rollouts, a small final evaluation
SMALL = ("members=8 eval_oracle=false eval_clip=false task_overrides.eval_length=30 "
         "task_overrides.eval_mppi.samples=32 task_overrides.eval_mppi.horizon=10")


def sh(cmd, timeout=60):
    """Runs cmd with bash, as a user would type it; (exit status, stdout and stderr together)."""
    r = subprocess.run(["bash", "-c", cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                       timeout=timeout)
    return r.returncode, r.stdout


class ReadmeCommands(unittest.TestCase):
    def test_rosrun_finds_one_labelling_script(self):
        rc, out = sh("rosrun hsbc_alignment label_queries.py --help")
        self.assertEqual(rc, 0, out)
        self.assertIn("--name", out)
        self.assertNotIn("non-unique", out)
        self.assertNotIn("loop", out)  # find's "File system loop detected"

    def test_a_session_answered_with_rosservice_ends_quietly(self):
        d = tempfile.mkdtemp(prefix="hsbc_readme_")
        bag = os.path.join(d, "labels.bag")
        launch = subprocess.Popen(
            ["bash", "-c", 'roslaunch hsbc_alignment learn.launch teacher:=none rounds:=2 planners:=0 '
                           'session_dir:=%s bag:=%s args:="%s"' % (d, bag, SMALL)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(iter(launch.stdout.readline, "")), daemon=True)
        reader.start()
        try:
            self.run_session(d)
            rc = launch.wait(timeout=120)
        finally:
            if launch.poll() is None:
                launch.terminate()
                launch.wait(timeout=30)
        reader.join(timeout=10)
        out = "".join(lines)
        self.assertEqual(rc, 0, out[-3000:])
        self.assertNotIn("has died", out)
        self.assertNotIn("REQUIRED", out)
        self.assertIn("learner: done", out)
        self.assertTrue(os.path.exists(os.path.join(d, "summary.json")), out[-3000:])
        # the bag the server wrote holds the dataset: every query once, every answer
        n = len(answers(os.path.join(d, "preferences.log")))
        self.assertEqual(n, 20)
        rc, info = sh("rosrun hsbc_alignment hsbc_dataset info %s" % bag)
        self.assertEqual(rc, 0, info)
        self.assertRegex(info, r"\b20 answer", info)
        shutil.rmtree(d, ignore_errors=True)

    def run_session(self, d):
        rospy.wait_for_service("/preference_server/pending", timeout=60)
        rospy.wait_for_service("/learner/get_status", timeout=60)
        pending = rospy.ServiceProxy("/preference_server/pending", ListPending)
        answer = rospy.ServiceProxy("/preference_server/answer", AnswerQuery)
        t0 = time.time()
        while not pending(False).headers:
            self.assertLess(time.time() - t0, 60, "no query asked")
            time.sleep(0.1)
        # the README's commands
        rc, out = sh('rosservice call /preference_server/pending "with_segments: false"')
        self.assertEqual(rc, 0, out)
        ids = [int(x) for x in re.findall(r"^\s*id: (\d+)$", out, re.M)]
        self.assertTrue(ids, out)
        self.assertNotIn("features", out, "with_segments false lists no segment fields")
        self.assertLessEqual(len(out.splitlines()), 2 + 12 * len(ids), out)
        rc, out = sh("rosservice call /preference_server/answer \"{query_id: %d, answer: 1, answerer: 'alice'}\"" % ids[0])
        self.assertEqual(rc, 0, out)
        self.assertIn("success: True", out)
        t0 = time.time()
        while True:  # the answer reaches the learner over the ~answers topic
            rc, out = sh("rosservice call /learner/get_status")
            self.assertEqual(rc, 0, out)
            if re.search(r"^\s*answered: 1$", out, re.M) or time.time() - t0 > 20:
                break
            time.sleep(0.2)
        self.assertRegex(out, re.compile(r"^\s*answered: 1$", re.M), "answers so far in the open round")
        self.assertRegex(out, re.compile(r"^\s*round: 0$", re.M))
        for cmd in ('rosservice call /learner/pause "data: true"', "rosservice call /learner/save",
                    'rosservice call /learner/pause "data: false"'):
            rc, out = sh(cmd)
            self.assertEqual(rc, 0, cmd + ": " + out)
            self.assertIn("success: True", out, cmd)
        self.assertTrue(os.path.exists(os.path.join(d, "ensemble.txt")))
        # the rest answered by a program, until the session is done
        status = []
        sub = rospy.Subscriber("/learner/status", LearningStatus, lambda m: status.append(m.state))
        t0 = time.time()
        while not (status and status[-1] in ("done", "failed")):
            self.assertLess(time.time() - t0, 150, "the session did not end")
            try:
                for h in pending(False).headers:
                    answer(h.id, 0, "bob")
            except rospy.ServiceException:
                pass  # the server has ended with the session
            time.sleep(0.1)
        sub.unregister()
        self.assertEqual(status[-1], "done")


if __name__ == "__main__":
    rospy.init_node("test_readme_commands", anonymous=True)
    rostest.rosrun("hsbc_alignment", "readme_commands", ReadmeCommands)
