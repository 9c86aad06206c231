#!/usr/bin/env python3
"""rostest: the synthetic teacher answers nothing before the learner has taken the session up on its status topic
(a learner that refused a resume publishes none, and the dataset's pending queries stay for their people), and
answers once it has."""
import os
import subprocess
import tempfile
import time
import unittest

import rospy
import rostest
from hsbc_alignment.msg import LearningStatus
from hsbc_testing import answers, submit_tiny_queries, wait_for

PKG = "hsbc_alignment"


class TeacherWaits(unittest.TestCase):
    def test_no_answer_before_the_learner_accepts_the_session(self):
        dataset = os.path.join(tempfile.mkdtemp(prefix="hsbc_teacher_"), "preferences.log")
        server = subprocess.Popen(["rosrun", PKG, "preference_server", "__name:=preference_server",
                                   "_dataset:=" + dataset], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        teacher = subprocess.Popen(["rosrun", PKG, "synthetic_teacher", "__name:=synthetic_teacher", "_teacher:=oracle",
                                    "_session_status:=/fake_learner/status"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        status = rospy.Publisher("/fake_learner/status", LearningStatus, queue_size=1, latch=True)
        try:
            self.assertTrue(submit_tiny_queries(3, 0, 1.0).success)
            time.sleep(3.0)
            self.assertEqual(answers(dataset), [], "answered with no learner")
            status.publish(LearningStatus(state="starting"))
            wait_for(lambda: len(answers(dataset)) == 3, 30, "the teacher's answers once the learner runs")
            self.assertEqual({a[2] for a in answers(dataset)}, {"teacher:oracle"})
        finally:
            for p in (teacher, server):
                p.terminate()
                p.wait(timeout=30)


if __name__ == "__main__":
    rospy.init_node("test_teacher_waits")
    rostest.rosrun(PKG, "teacher_waits_checks", TeacherWaits)
