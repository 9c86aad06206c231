"""Helpers shared by the Python rostests (imported from the test scripts' own directory)."""
import math
import os
import time

import rospy
from hsbc_alignment.msg import Query, Segment
from hsbc_alignment.srv import SubmitQueries


def tiny_segment(seed):
    """A two-step segment of one feature: enough for the server, the labelling script and the panel."""
    s = Segment()
    s.traj_seed, s.start, s.length, s.feature_dim = seed, 0, 2, 1
    s.features = [0.5, 0.25]
    s.true_reward = [1.0, 0.0]
    return s


def cartpole_segment(seed, swing, length=40):
    """A cartpole segment with states (nq 2: the cart's x, the pole's angle, 0 up) for the clip renderer and the
    query markers: swing, the cart runs right as the pole swings up; otherwise the pole hangs, swaying, as the
    cart drifts left."""
    s = tiny_segment(seed)
    s.length, s.nq, s.nv = length, 2, 2
    s.features, s.true_reward = [0.0] * length, [0.0] * length
    s.qpos, s.qvel = [], [0.0] * (2 * length)
    for t in range(length):
        f = t / (length - 1)
        s.qpos += [-1.0 + 1.5 * f, math.pi * (1 - f)] if swing else [0.6 - 1.0 * f, math.pi + 0.4 * math.sin(6 * f)]
    return s


def cartpole_segments(i):
    return cartpole_segment(10 + i, True), cartpole_segment(20 + i, False)


def submit_tiny_queries(count, round_, disagreement, server="/preference_server",
                        segments=lambda i: (tiny_segment(10 + i), tiny_segment(20 + i))):
    """Submits queries 0 .. count-1 (one group) of tiny segments (or segments(i), a pair); returns the server's
    response."""
    rospy.wait_for_service(server + "/submit", timeout=30)
    qs = []
    for i in range(count):
        q = Query()
        q.id, q.round, q.group, q.disagreement = i, round_, 0, disagreement
        q.first, q.second = segments(i)
        qs.append(q)
    return rospy.ServiceProxy(server + "/submit", SubmitQueries)(qs, 0, 0.0)


def answers(dataset):
    """The answer records of a preferences.log, in order: (query id, answer, answerer)."""
    out = []
    if os.path.exists(dataset):
        for line in open(dataset):
            f = line.split()
            if f and f[0] == "A":
                out.append((int(f[1]), f[2], f[3]))
    return out


def wait_for(pred, timeout, what=None):
    """pred()'s first true value within timeout seconds; None then, or AssertionError naming `what` if given."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        r = pred()
        if r:
            return r
        time.sleep(0.05)
    if what:
        raise AssertionError("timed out waiting for " + what)
    return None
