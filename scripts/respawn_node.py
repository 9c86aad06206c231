#!/usr/bin/env python3
"""Runs a node and starts it again when it is killed or crashes, until it ends by itself.

The launch files put it in front of every node (launch-prefix) unless respawn:=false:

    respawn_node.py [--delay S] [--max-restarts N] [--end-launch] -- COMMAND [ARGS...]

- The node ends by itself (any exit status): this ends with the same status, so a session that is done ends its
  launch quietly, and a node that refuses its settings (exit status 1, with its message) is not started again.
- The node dies by a signal (SIGKILL, SIGSEGV, SIGABRT, ...) that this wrapper did not pass on: it is started again
  after --delay seconds (default 1), with the environment variable HSBC_RESPAWN set to the number of restarts, which
  tells the node to continue where it was: the learner resumes its session from the checkpoint and the dataset, the
  synthetic teacher takes its answer stream back from the parameter server.
- SIGINT, SIGTERM and SIGHUP (roslaunch stopping the launch) are passed on to the node; the wrapper then waits for it
  and ends with its status. If the wrapper itself is killed, the node gets SIGTERM (PR_SET_PDEATHSIG).
- More than --max-restarts (default 20) restarts, or 5 deaths in a row within 5 seconds of their start: the wrapper
  gives up with the node's status (a node that cannot stay up is not restarted forever).
- --end-launch (the learner's): once the node has ended for good, and not because the launch is stopping, the
  wrapper stops the roslaunch that started it (SIGINT to its parent, after 1 s for the other nodes to end by
  themselves). A launch that started its own master otherwise stays up, with the master, after the session.
"""
import argparse
import ctypes
import os
import signal
import subprocess
import sys
import time

_PR_SET_PDEATHSIG = 1


def _die_with_parent():
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


class Runner:
    """Runs the command, again after each death by a signal, and passes stopping signals on to it."""

    def __init__(self, cmd, name, delay, max_restarts):
        self.cmd, self.name, self.delay, self.max_restarts = cmd, name, delay, max_restarts
        self.child = None
        self.stopping = False

    def forward(self, sig, _frame):
        self.stopping = True
        if self.child is not None and self.child.poll() is None:
            try:
                self.child.send_signal(sig)
            except ProcessLookupError:
                pass

    def run(self):
        """The node's exit status (128 + signal for a death by a signal)."""
        restarts = 0
        quick_deaths = 0
        while True:
            env = dict(os.environ)
            if restarts > 0:
                env["HSBC_RESPAWN"] = str(restarts)
            started = time.monotonic()
            self.child = subprocess.Popen(self.cmd, env=env, preexec_fn=_die_with_parent)
            rc = self.child.wait()
            if rc >= 0:
                return rc
            sig = -rc
            if self.stopping:
                return 128 + sig
            try:
                signame = signal.Signals(sig).name
            except ValueError:
                signame = "signal %d" % sig
            quick_deaths = quick_deaths + 1 if time.monotonic() - started < 5.0 else 0
            if restarts >= self.max_restarts or quick_deaths >= 5:
                _say("%s died by %s; not starting it again (%d restarts%s)" %
                     (self.name, signame, restarts, ", 5 quick deaths in a row" if quick_deaths >= 5 else ""))
                return 128 + sig
            restarts += 1
            _say("%s died by %s; starting it again in %.1f s (restart %d)" % (self.name, signame, self.delay, restarts))
            deadline = time.monotonic() + self.delay
            while not self.stopping and time.monotonic() < deadline:
                time.sleep(0.05)
            if self.stopping:
                return 128 + sig


def _say(text):
    sys.stderr.write("[respawn] %s\n" % text)
    sys.stderr.flush()


def end_parent_launch(name):
    """SIGINT to the parent process if it is a roslaunch."""
    parent = os.getppid()
    try:
        with open("/proc/%d/cmdline" % parent, "rb") as f:
            cmdline = f.read().split(b"\0")
    except OSError:
        return
    if not any(os.path.basename(c) == b"roslaunch" for c in cmdline[:2]):
        return
    time.sleep(1.0)  # the other nodes end by themselves when the session's status says done
    _say("%s has ended: stopping the launch" % name)
    try:
        os.kill(parent, signal.SIGINT)
    except ProcessLookupError:
        pass


def main(argv):
    p = argparse.ArgumentParser(prog="respawn_node.py", description=__doc__.splitlines()[0])
    p.add_argument("--delay", type=float, default=1.0, help="seconds before a restart (default 1)")
    p.add_argument("--max-restarts", type=int, default=20, help="restarts before giving up (default 20)")
    p.add_argument("--end-launch", action="store_true", help="stop the parent roslaunch when the node has ended")
    p.add_argument("command", nargs=argparse.REMAINDER, help="the node's command line")
    a = p.parse_args(argv)
    cmd = a.command[1:] if a.command and a.command[0] == "--" else a.command
    if not cmd:
        p.error("no command to run")
    if a.delay < 0 or a.max_restarts < 0:
        p.error("--delay and --max-restarts must be >= 0")
    name = os.path.basename(cmd[0])
    for arg in cmd:  # roslaunch passes __name:=<node>
        if arg.startswith("__name:="):
            name = arg[len("__name:="):]
    runner = Runner(cmd, name, a.delay, a.max_restarts)
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, runner.forward)
    rc = runner.run()
    if a.end_launch and not runner.stopping:
        end_parent_launch(name)
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
