#!/usr/bin/env python3
"""rostest: the query_markers node. With nothing pending it says so (DELETEALL, "no query pending", latched); a
query without cartpole states is refused with a warning and the next one is shown instead, both segments side by
side, a frame every 1/fps s, looping; once both are answered the node says again that nothing is pending."""
import threading
import time
import unittest

import rospy
import rostest
from hsbc_alignment.srv import AnswerQuery
from rosgraph_msgs.msg import Log
from visualization_msgs.msg import Marker, MarkerArray
from hsbc_testing import cartpole_segments, submit_tiny_queries, tiny_segment, wait_for

PKG = "hsbc_alignment"


def title(m):
    return next((k.text for k in m.markers if k.ns == "title"), None)


class QueryMarkersNode(unittest.TestCase):
    def test_idle_replay_refusal_and_idle_again(self):
        lock = threading.Lock()
        got, warnings = [], []

        def on_markers(m):
            with lock:
                got.append((time.time(), m))

        def on_log(m):
            if m.name.endswith("query_markers") and m.level == Log.WARN:
                warnings.append(m.msg)
        rospy.Subscriber("/rosout", Log, on_log)
        rospy.Subscriber("/query_markers/markers", MarkerArray, on_markers)

        def last():
            with lock:
                return got[-1][1] if got else None
        idle = wait_for(last, 30, "the idle message")
        self.assertEqual(idle.markers[0].action, Marker.DELETEALL)
        self.assertEqual(title(idle), "no query pending")

        # query 0 has no states (a dataset's tiny segments): refused; query 1, cartpole's, is shown
        pair = lambda i: (tiny_segment(10), tiny_segment(20)) if i == 0 else cartpole_segments(i)
        self.assertTrue(submit_tiny_queries(2, 5, 0.8, segments=pair).success)
        wait_for(lambda: (title(last()) or "").startswith("query 1 "), 20, "query 1 replayed")
        wait_for(lambda: any("query 0 not shown" in w for w in warnings), 20, "a warning about query 0")
        with lock:
            n0 = len(got)
        time.sleep(2.0)
        with lock:
            frames = [m for _, m in got[n0:]]
        self.assertGreater(len(frames), 25, "about 40 frames in 2 s at 20 fps")
        self.assertLess(len(frames), 60)
        m = frames[-1]
        first = [k for k in m.markers if k.ns == "first"]
        second = [k for k in m.markers if k.ns == "second"]
        self.assertEqual(len(first), 10)
        self.assertEqual(len(second), 10)
        self.assertLess(max(k.pose.position.x for k in first), min(k.pose.position.x for k in second))
        self.assertTrue(all(k.header.frame_id == "world" for k in m.markers))
        steps = {title(f).split("step")[1].strip() for f in frames}
        self.assertGreater(len(steps), 20, "the replay moves on (and loops: 40 steps in 2 s)")

        answer = rospy.ServiceProxy("/preference_server/answer", AnswerQuery)
        for i in (0, 1):
            self.assertTrue(answer(i, 0, "tester").success)
        again = wait_for(lambda: title(last()) == "no query pending" and last(), 20, "the idle message again")
        self.assertEqual(again.markers[0].action, Marker.DELETEALL)


if __name__ == "__main__":
    rospy.init_node("test_query_markers_node")
    rostest.rosrun(PKG, "query_markers_checks", QueryMarkersNode)
