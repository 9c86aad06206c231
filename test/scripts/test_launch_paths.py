#!/usr/bin/python3
"""Relative paths in launch arguments mean the directory roslaunch was started in, not ROS_HOME, where roslaunch
starts its nodes: a user's own task file next to them (task:=robot.yaml), session_dir:=s1, and replay.launch's
dataset:=s1/preferences.log. Runs run_session.sh (its own master, on a private port) in a fresh directory: a short
reacher session, then a replay of its dataset; a launch argument of the wrong type is refused, naming what it
must be; and a session stopped by Ctrl-C says how to go on, and that command finishes it as if it had never
stopped. Needs the build
(HSBC_NO_SETUP=1); about two minutes.

    /usr/bin/python3 test/scripts/test_launch_paths.py     (or through nosetests)
"""
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class LaunchPaths(unittest.TestCase):
    def setUp(self):
        self.work = tempfile.mkdtemp(prefix="hsbc launch paths ")  # a space in the path, too
        self.ros_home = os.path.join(self.work, "ros_home")
        os.makedirs(self.ros_home)
        shutil.copy(os.path.join(ROOT, "models", "reacher.xml"), self.work)
        with open(os.path.join(ROOT, "config", "tasks", "reacher.yaml")) as f:
            task = f.read()
        self.assertIn("../../models/reacher.xml", task)
        with open(os.path.join(self.work, "robot.yaml"), "w") as f:
            f.write(task.replace("../../models/reacher.xml", "reacher.xml"))

    def tearDown(self):
        shutil.rmtree(self.work, ignore_errors=True)

    def run_session(self, *args):
        env = dict(os.environ, HSBC_NO_SETUP="1", ROS_HOME=self.ros_home, PWD=self.work,
                   ROS_MASTER_URI="http://localhost:11797")
        return subprocess.run([os.path.join(ROOT, "scripts", "run_session.sh")] + list(args), cwd=self.work, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)

    def ros_env(self, port, **more):
        """The environment of a ROS command run directly: this test's ROS_HOME, a master of its own, ROS's python."""
        return dict(os.environ, ROS_HOME=self.ros_home, ROS_MASTER_URI="http://localhost:%d" % port,
                    PATH="/usr/bin:" + os.environ.get("PATH", ""), **more)

    def summary(self, d):
        with open(os.path.join(self.work, d, "summary.json")) as f:
            return json.load(f)

    def test_a_task_file_session_dir_and_dataset_given_relative(self):
        r = self.run_session("task:=robot.yaml", "session_dir:=s1", "rounds:=1", "hsbc.max_steps=20")
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        s = self.summary("s1")
        self.assertEqual(os.path.realpath(s["task_file"]), os.path.realpath(os.path.join(self.work, "robot.yaml")))
        self.assertEqual(s["labels"], 10)
        self.assertTrue(os.path.isfile(os.path.join(self.work, "s1", "preferences.log")))  # the server's, too
        self.assertFalse(os.path.exists(os.path.join(self.ros_home, "s1")), "a node wrote into ROS_HOME")
        with open(os.path.join(self.work, "s1", "summary.json")) as f:
            summary = f.read()
        # the same command again is refused (the directory holds a session), and says so in its exit status
        r = self.run_session("task:=robot.yaml", "session_dir:=s1", "rounds:=1", "hsbc.max_steps=20")
        self.assertNotEqual(r.returncode, 0, r.stdout[-4000:])
        self.assertIn("already holds a session", r.stdout)
        self.assertIn("the session did not finish", r.stdout)
        with open(os.path.join(self.work, "s1", "summary.json")) as f:
            self.assertEqual(f.read(), summary)

        r = self.run_session("replay.launch", "dataset:=s1/preferences.log", "task:=robot.yaml", "session_dir:=r1",
                             "method:=bt")
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        s = self.summary("r1")
        self.assertEqual(s["method"], "bt")
        self.assertEqual(s["labels"], 10)
        self.assertFalse(os.path.exists(os.path.join(self.ros_home, "r1")), "a node wrote into ROS_HOME")

        # roslaunch itself, which starts its own master: the launch ends with the replay
        env = self.ros_env(11796)
        r = subprocess.run(["roslaunch", "hsbc_alignment", "replay.launch", "dataset:=s1/preferences.log",
                            "task:=robot.yaml", "session_dir:=r2"], cwd=self.work, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        self.assertEqual(self.summary("r2")["labels"], 10)
        self.assertIn("learner has ended: stopping the launch", r.stdout)

    def test_roslaunch_started_by_a_program_whose_pwd_is_stale(self):
        # a program that starts roslaunch in another directory (subprocess cwd=) leaves PWD as it was: the nodes
        # take the directory roslaunch runs in, not PWD
        env = self.ros_env(11798, PWD="/")
        # (and a session_dir of digits, which roslaunch would pass as a number but for the launch file's type="str")
        r = subprocess.run(["roslaunch", "hsbc_alignment", "learn.launch", "task:=robot.yaml", "session_dir:=3",
                            "rounds:=1", "args:=hsbc.max_steps=20"], cwd=self.work, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        self.assertEqual(self.summary("3")["labels"], 10)
        self.assertIn("relative paths are taken from %s" % self.work, r.stdout)

    def test_ctrl_c_mid_session_says_how_to_go_on_and_the_resume_finishes_it(self):
        env = self.ros_env(11799)
        p = subprocess.Popen(["roslaunch", "hsbc_alignment", "learn.launch", "task:=robot.yaml", "session_dir:=s4",
                              "rounds:=3", "teacher_delay:=0.3", "args:=hsbc.max_steps=20"], cwd=self.work, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        rounds = os.path.join(self.work, "s4", "rounds.csv")
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and p.poll() is None:  # Ctrl-C once the first round is done
            if os.path.isfile(rounds):
                with open(rounds) as f:
                    if f.read().count("\n") >= 2:
                        break
            time.sleep(0.2)
        self.assertIsNone(p.poll(), "the session ended before it could be stopped")
        os.killpg(p.pid, signal.SIGINT)
        out = p.communicate(timeout=120)[0]
        m = re.search(r"stopped by ROS before the session ended \(([12]) of 3 rounds done\); the same launch with "
                      r"the same arguments and resume:=true session_dir:=(\S+) goes on from there", out)
        self.assertIsNotNone(m, out[-4000:])
        self.assertEqual(os.path.realpath(os.path.join(self.work, m.group(2))),  # as given: from where it ran
                         os.path.realpath(os.path.join(self.work, "s4")))
        self.assertFalse(os.path.exists(os.path.join(self.work, "s4", "summary.json")))
        # the command it names finishes the session
        r = self.run_session("task:=robot.yaml", "session_dir:=s4", "rounds:=3", "teacher_delay:=0.3", "resume:=true",
                             "hsbc.max_steps=20")
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        self.assertEqual(self.summary("s4")["labels"], 30)
        self.assertNotIn("stopped by ROS", r.stdout)
        self.assertIn("answer stream restored from s4/teacher.state", r.stdout)
        # with the labels and the ensemble of an uninterrupted session: the new teacher went on with the old one's
        # answer stream (restarted from its beginning, it would flip other labels)
        r = self.run_session("task:=robot.yaml", "session_dir:=s5", "rounds:=3", "hsbc.max_steps=20")
        self.assertEqual(r.returncode, 0, r.stdout[-4000:])
        for name in ("labels.csv", "ensemble.txt"):
            with open(os.path.join(self.work, "s4", name)) as a, open(os.path.join(self.work, "s5", name)) as b:
                self.assertEqual(a.read(), b.read(), name)
        # the stream of another teacher or seed is refused, naming both
        env = self.ros_env(11795)
        core = subprocess.Popen(["roscore", "-p", "11795"], env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            r = subprocess.run(["rosrun", "hsbc_alignment", "synthetic_teacher", "_teacher:=flips:3", "_seed:=1",
                                "_resume:=true", "_state_file:=s4/teacher.state"], cwd=self.work, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
            # and a teacher started again after a kill on a master that has lost its ~state takes the file
            t = subprocess.Popen(["rosrun", "hsbc_alignment", "synthetic_teacher", "_teacher:=flips:2", "_seed:=1",
                                  "_state_file:=s4/teacher.state"], cwd=self.work, env=dict(env, HSBC_RESPAWN="1"),
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
            said = ""
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and "answer stream restored" not in said:
                line = t.stdout.readline()
                if not line:
                    break
                said += line
            os.killpg(t.pid, signal.SIGINT)
            said += t.communicate(timeout=60)[0]
        finally:
            os.killpg(core.pid, signal.SIGINT)
            core.wait(timeout=60)
        self.assertEqual(r.returncode, 1, r.stdout[-4000:])
        self.assertIn("is the answer stream of 'teacher flips:2 seed 1', not of this 'teacher flips:3 seed 1'", r.stdout)
        self.assertIn("answer stream restored from s4/teacher.state (30 answers given", said)

    def test_a_launch_argument_of_the_wrong_type_is_named_with_what_it_must_be(self):
        r = self.run_session("task:=robot.yaml", "session_dir:=s2", "ttl:=soon")
        self.assertNotEqual(r.returncode, 0, r.stdout[-4000:])
        self.assertIn("parameter /learner/ttl must be a number", r.stdout)
        self.assertFalse(os.path.exists(os.path.join(self.work, "s2", "summary.json")))


if __name__ == "__main__":
    unittest.main()
