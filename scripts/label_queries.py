#!/usr/bin/env python3
"""Answer a learning session's preference queries from a terminal (no display needed).

    rosrun hsbc_alignment label_queries.py --name alice [--open] [--clips DIR] [--server preference_server]

Shows the oldest pending query (once its clip is rendered, when a clip renderer runs), tells where its clip is
(and opens it with --open when a display and a viewer are there), reads one key per line:
    1  the first (left) segment is better     2  the second (right) one is better
    e  about equal                            s  can't tell (skip: another query is asked instead)
    q  quit
and answers through the preference server's ~answer service, which records it, marked with --name, before it
acknowledges. Any other input is refused and the query asked again. Waits, and goes on, when the server restarts;
ends when the session does (the learner's status says done or failed).
Several people may answer one session at once; a query someone else answered first is refused with the server's
message and the next one is shown.
"""
import argparse
import os
import select
import shutil
import subprocess
import sys
import time

import rospy
from hsbc_alignment.msg import Answer, LearningStatus
from hsbc_alignment.srv import AnswerQuery, ListPending

KEYS = {"1": Answer.FIRST, "2": Answer.SECOND, "e": Answer.EQUAL, "s": Answer.SKIP}
NAMES = {Answer.FIRST: "first better", Answer.SECOND: "second better", Answer.EQUAL: "equal", Answer.SKIP: "can't tell"}
PROMPT = "[1] first better  [2] second better  [e] equal  [s] can't tell  [q] quit > "


def say(text):
    print(text, flush=True)


class LineReader:
    """Lines from standard input without blocking while no query is there (so the end of input is noticed)."""

    def __init__(self, fd=0):
        self.fd, self.buf, self.eof = fd, b"", False

    def poll(self, timeout):
        """A line (with its newline), "" at the end of input, or None when none came within timeout seconds."""
        while b"\n" not in self.buf and not self.eof:
            r, _, _ = select.select([self.fd], [], [], timeout)
            if not r:
                return None
            chunk = os.read(self.fd, 4096)
            if not chunk:
                self.eof = True
            self.buf += chunk
        if b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
            return line.decode(errors="replace") + "\n"
        line, self.buf = self.buf, b""
        return line.decode(errors="replace")

    def unread(self, line):
        """Puts a line poll() returned back in front of the input."""
        self.buf = line.encode() + self.buf


class Labeller:
    def __init__(self, args):
        self.args = args
        self.server = args.server.rstrip("/")
        self.answered = 0
        self.input = LineReader()
        self.quit = False
        self.skipped = set()  # queries this person could not tell: not shown again
        self.ended = None  # "done" or "failed" once the session's status says so
        self.status_sub = None
        self.subscribe_status()
        self.clips = args.clips
        if self.clips is None and not args.no_clips:
            self.clips = rospy.get_param("/clip_renderer/clip_dir", None)
        self.viewer = None
        if args.open and os.environ.get("DISPLAY"):
            for v in ("xdg-open", "eog", "feh", "display", "ffplay"):
                if shutil.which(v):
                    self.viewer = v
                    break
            if not self.viewer:
                say("label_queries: --open: no viewer found (xdg-open, eog, feh, display, ffplay)")

    def subscribe_status(self):
        """(Again) subscribes to the session's status: a master started anew (a session resumed under a new
        roslaunch) does not know this process's earlier subscription."""
        if not self.args.session_status:
            return
        if self.status_sub is not None:
            self.status_sub.unregister()
        self.status_sub = rospy.Subscriber(self.args.session_status, LearningStatus, self.on_status)

    def on_status(self, m):
        if m.state in ("done", "failed"):
            self.ended = m.state

    def session_nodes_up(self):
        """Whether the master knows the server or the learner (the node publishing the session's status)."""
        try:
            pubs, _, srvs = rospy.get_master().getSystemState()[2]
        except Exception:  # no master: nothing of the session runs either
            return False
        names = [s[0] for s in srvs] + [t[0] for t in pubs]
        return any(n.startswith(self.server + "/") for n in names) or self.args.session_status in names

    def call(self, name, srv_type, *req):
        """Calls a server service, waiting (and saying so once) while the server is away; None once the session
        has ended, when q is typed while waiting, or when no node of the session has been there for --gone
        seconds."""
        full = self.server + "/" + name
        waiting, since = False, None
        while not rospy.is_shutdown() and not self.ended:
            try:
                rospy.wait_for_service(full, timeout=1.0)
                return rospy.ServiceProxy(full, srv_type)(*req)
            except (rospy.ROSException, rospy.ServiceException) as e:
                if not waiting:
                    say("label_queries: %s is not answering (%s); waiting for it (q quits)" %
                        (full, str(e).splitlines()[0]))
                    waiting, since = True, time.monotonic()
            line = self.input.poll(0.0)  # q quits; other input waits for its turn
            if line is not None and line.strip().lower() == "q":
                self.quit = True
                return None
            if line:
                self.input.unread(line)
            self.subscribe_status()  # a resumed session's new master: its latched status reaches us again
            if self.session_nodes_up():
                since = time.monotonic()
            elif time.monotonic() - since > self.args.gone:
                say("label_queries: neither %s nor the learner has been there for %g s: the session has ended" %
                    (self.server, self.args.gone))
                self.ended = "gone"
                return None
        return None

    def clip_of(self, qid):
        if not self.clips:
            return None
        for ext in ("gif", "mp4"):
            p = os.path.join(self.clips, "query_%d.%s" % (qid, ext))
            if os.path.exists(p):
                return p
        return ""  # a clip directory, but this query's clip is not rendered yet

    def next_query(self):
        said_wait = False
        while not rospy.is_shutdown() and not self.ended:
            # without clips the segments say which rollout and steps a query shows
            res = self.call("pending", ListPending, not self.clips)
            if res is None:
                return None, 0
            ready = [q for q in (res.queries or res.headers) if q.id not in self.skipped and self.clip_of(q.id) != ""]
            if ready:
                return ready[0], len(res.headers)
            if not said_wait:
                say("label_queries: no query to answer yet (%d pending%s); waiting" %
                    (len(res.headers), ", waiting for clips in " + self.clips if self.clips and res.headers else ""))
                said_wait = True
            line = self.input.poll(0.2)
            if line == "" or (line is not None and line.strip().lower() == "q"):
                self.quit = True
                return None, 0
            if line is not None:
                say("  no query is waiting for an answer yet ('%s' ignored; q quits)" % line.strip())
        return None, 0

    def run(self):
        say("label_queries: answering %s as '%s'%s" % (self.server, self.args.name,
                                                      ", clips from " + self.clips if self.clips else ""))
        while not rospy.is_shutdown():
            q, pending = self.next_query()
            if q is None:
                say("label_queries: %s%d answered" % ("the session has ended (%s); " % self.ended if self.ended else "",
                                                     self.answered))
                return 0
            clip = self.clip_of(q.id)
            say("")
            say("query %d (round %d, disagreement %.2f): %d pending, %d answered by %s" %
                (q.id, q.round, q.disagreement, pending, self.answered, self.args.name))
            if clip:
                say("  clip: %s  (left: first, right: second)" % clip)
                if self.viewer:
                    subprocess.Popen([self.viewer, clip], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            elif hasattr(q, "first"):
                say("  first: rollout %d from step %d; second: rollout %d from step %d (no clips: start a "
                    "clip_renderer, or use learn_human.launch)" % (q.first.traj_seed, q.first.start,
                                                                   q.second.traj_seed, q.second.start))
            while not rospy.is_shutdown():
                sys.stdout.write(PROMPT)
                sys.stdout.flush()
                line = self.input.poll(0.2)
                while line is None and not self.ended:
                    line = self.input.poll(0.2)
                if line is None:
                    say("")
                    say("label_queries: the session has ended (%s); %d answered" % (self.ended, self.answered))
                    return 0
                if line == "":  # end of input
                    say("")
                    say("label_queries: end of input; %d answered" % self.answered)
                    return 0
                key = line.strip().lower()
                if key == "q":
                    say("label_queries: %d answered" % self.answered)
                    return 0
                if key not in KEYS:
                    say("  '%s' is not an answer: type 1, 2, e or s (or q to quit)" % line.strip())
                    continue
                res = self.call("answer", AnswerQuery, q.id, KEYS[key], self.args.name)
                if res is None:
                    return 0
                if res.success:
                    self.answered += 1
                    if KEYS[key] == Answer.SKIP:
                        self.skipped.add(q.id)
                    say("  recorded: %s (%s)" % (NAMES[KEYS[key]], res.message))
                else:
                    say("  refused: %s" % res.message)
                break
            if self.args.max and self.answered >= self.args.max:
                say("label_queries: %d answered, as asked (--max)" % self.answered)
                return 0
        return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--name", default=os.environ.get("USER") or "person", help="who answers (kept with every answer)")
    ap.add_argument("--server", default="preference_server", help="the preference server's namespace")
    ap.add_argument("--clips", default=None, help="clip directory (default: the clip_renderer's ~clip_dir, if one runs)")
    ap.add_argument("--no-clips", action="store_true", help="do not wait for clips")
    ap.add_argument("--open", action="store_true", help="open each clip with a viewer when a display is there")
    ap.add_argument("--max", type=int, default=0, help="stop after this many answers (0: never)")
    ap.add_argument("--session-status", default="/learner/status",
                    help="the learner's status topic: the script ends when it says done or failed ('': never)")
    ap.add_argument("--gone", type=float, default=30.0,
                    help="while the server is away, end after this many seconds in which neither the server nor "
                         "the learner is known to the master (the session ended unseen)")
    args = ap.parse_args(rospy.myargv()[1:])
    if not args.name.strip():
        ap.error("--name must not be empty (it is kept with every answer)")
    if not args.gone > 0:
        ap.error("--gone must be > 0 seconds")
    rospy.init_node("label_queries", anonymous=True, disable_signals=True)
    try:
        return Labeller(args).run()
    except KeyboardInterrupt:
        say("")
        return 0


if __name__ == "__main__":
    sys.exit(main())
