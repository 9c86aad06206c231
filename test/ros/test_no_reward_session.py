#!/usr/bin/env python3
"""rostest: a session on a model with no ground-truth reward, answered only by a scripted client through
/preference_server/answer. The client prefers the segment whose elbow is bent more on average (a consistent person);
the session runs to the end and reports what can be known without a ground truth: the return under the learned
reward, the agreement with the labels, survivors, a clip of the evaluation rollout; oracle, Pearson and false-label
counts are null or empty, never a made-up number."""
import csv
import json
import os
import time
import unittest

import rospy
import rostest
from hsbc_alignment.msg import LearningStatus
from hsbc_alignment.srv import AnswerQuery, ListPending
from hsbc_testing import answers

PKG = "hsbc_alignment"


def mean_elbow(segment):
    """Mean elbow angle of a segment (qpos is column by column: nq = 2, the elbow second)."""
    q = segment.qpos
    return sum(q[1::2]) / max(1, len(q) // 2)


class NoRewardSession(unittest.TestCase):
    def test_a_person_answers_a_task_without_a_reward(self):
        session_dir = rospy.get_param("~session_dir")
        status = {}
        rospy.Subscriber("/learner/status", LearningStatus, lambda m: status.update(last=m))
        rospy.wait_for_service("/preference_server/pending", timeout=60)
        pending = rospy.ServiceProxy("/preference_server/pending", ListPending)
        answer = rospy.ServiceProxy("/preference_server/answer", AnswerQuery)
        given = {}
        t0 = time.time()
        while time.time() - t0 < 200 and not rospy.is_shutdown():
            s = status.get("last")
            if s is not None and s.state in ("done", "failed"):
                break
            try:
                queries = pending(True).queries
            except rospy.ServiceException:
                time.sleep(0.2)
                continue
            for q in queries:
                if q.id in given:
                    continue
                self.assertEqual(len(q.first.true_reward), 0, "a segment of a task without a reward carries none")
                a = 0 if mean_elbow(q.first) >= mean_elbow(q.second) else 1
                r = answer(q.id, a, "script")
                self.assertTrue(r.success, r.message)
                given[q.id] = a
            time.sleep(0.05)
        s = status.get("last")
        self.assertIsNotNone(s, "no status from the learner")
        self.assertEqual(s.state, "done", s.message)
        self.assertEqual(s.round, 4)
        self.assertIn("no ground truth", s.message)

        got = answers(os.path.join(session_dir, "preferences.log"))
        self.assertEqual(len(got), 40)
        self.assertEqual(set(a[2] for a in got), {"script"})
        self.assertEqual(len(given), 40)

        with open(os.path.join(session_dir, "summary.json")) as f:
            summary = json.load(f)
        self.assertFalse(summary["ground_truth"])
        self.assertEqual(summary["teacher"], "none")
        self.assertEqual(summary["answerers"], ["script"])
        for key in ("oracle_return", "fraction_of_oracle", "pearson", "learned_return"):
            self.assertIsNone(summary[key], key)
        self.assertIsInstance(summary["learned_reward_return"], float)
        self.assertGreater(summary["label_agreement"], 0.5)
        self.assertEqual(summary["labels"], 40)

        with open(os.path.join(session_dir, "rounds.csv")) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), 4)
        for r in rows:
            self.assertEqual(r["false_labels"], "")
            self.assertEqual(r["eval_return"], "")
            self.assertEqual(r["eval_pearson"], "")
            self.assertGreaterEqual(int(r["survivors"]), 0)
        with open(os.path.join(session_dir, "labels.csv")) as f:
            labels = list(csv.DictReader(f))
        self.assertEqual(len(labels), 40)
        self.assertTrue(all(l["first_true_mean"] == "" and l["second_true_mean"] == "" for l in labels))
        with open(os.path.join(session_dir, "evaluation.gif"), "rb") as f:
            self.assertEqual(f.read(6), b"GIF89a")
        with open(os.path.join(session_dir, "learning_curve.png"), "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")


if __name__ == "__main__":
    rospy.init_node("test_no_reward_session")
    rostest.rosrun(PKG, "no_reward_session_checks", NoRewardSession)
