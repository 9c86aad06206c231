#!/usr/bin/env python3
"""rostest: a session with people (learn_human.launch). The synthetic teacher gives the first 20 labels, then a
person answers through label_queries.py, shown each query only once its clip exists; the session finishes, every
answer in the dataset is marked with who gave it, and the clips are files a person can open."""
import os
import subprocess
import sys
import threading
import time
import unittest

import rospkg
import rospy
import rostest
from hsbc_alignment.msg import Clip, LearningStatus
from hsbc_testing import answers

PKG = "hsbc_alignment"


class HumanSession(unittest.TestCase):
    def test_simulated_labels_then_a_person_answering_rendered_queries(self):
        session_dir = rospy.get_param("~session_dir")
        status = {}
        clips = []
        rospy.Subscriber("/learner/status", LearningStatus, lambda m: status.update(last=m))
        rospy.Subscriber("/clip_renderer/clips", Clip, lambda m: clips.append(m))
        script = os.path.join(rospkg.RosPack().get_path(PKG), "scripts", "label_queries.py")
        p = subprocess.Popen([sys.executable, script, "--name", "alice"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        out = []
        shown = []

        def answer_each_shown_query():
            for line in p.stdout:
                out.append(line)
                if line.startswith("  clip: "):
                    shown.append(line.split()[1])
                    try:
                        p.stdin.write("2\n")
                        p.stdin.flush()
                    except (BrokenPipeError, ValueError):
                        return

        t = threading.Thread(target=answer_each_shown_query, daemon=True)
        t.start()
        t0 = time.time()
        while time.time() - t0 < 200 and not rospy.is_shutdown():
            s = status.get("last")
            if s is not None and s.state in ("done", "failed"):
                break
            time.sleep(0.1)
        p.stdin.close()
        p.wait(timeout=30)
        t.join(timeout=5)
        s = status.get("last")
        self.assertIsNotNone(s, "no status")
        self.assertEqual(s.state, "done", s.message + "".join(out))
        self.assertEqual(s.round, 3)

        got = answers(os.path.join(session_dir, "preferences.log"))
        self.assertEqual(len(got), 30, "".join(out))
        self.assertEqual([a[2] for a in got[:20]], ["teacher:oracle"] * 20)
        self.assertEqual([a[2] for a in got[20:]], ["alice"] * 10, "".join(out))
        self.assertTrue(all(a[1] == "SECOND" for a in got[20:]))
        # every query alice answered was shown with its clip, a GIF that exists
        self.assertEqual(len(shown), 10, "".join(out))
        for path in shown:
            with open(path, "rb") as f:
                self.assertEqual(f.read(6), b"GIF89a", path)
        alice_ids = set(a[0] for a in got[20:])
        clip_ids = set(c.query_id for c in clips)
        self.assertTrue(alice_ids <= clip_ids, "clips announced: %s" % sorted(clip_ids))
        for c in clips:
            self.assertGreater(c.frames, 0)
            self.assertEqual(c.width, 2 * 96 + 4)
            self.assertGreaterEqual((c.ready - c.posted).to_sec(), 0)


if __name__ == "__main__":
    rospy.init_node("test_human_session")
    rostest.rosrun(PKG, "human_session_checks", HumanSession)
