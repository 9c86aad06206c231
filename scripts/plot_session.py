#!/usr/bin/python3
"""Plot a learning session's curves, several sessions overlaid, or a results table.

    plot_session.py DIR [-o OUT.png] [--quiet]                    # DIR/learning_curve.png by default
    plot_session.py DIR1 DIR2 ... [--label A B ...] [-o OUT.png]  # overlaid; ./comparison.png by default
    plot_session.py --table bench/results/<task>_table.csv [-o OUT.png]   # the CSV's path with .png by default
    plot_session.py --table T.csv --paper hsbc-ref:20=0.88 --paper bt:20=0.35   # the paper's values beside
    plot_session.py --table T.csv --methods hsbc-auto,hsbc-0.3,bt              # the bars in this order

A session directory is one an hsbc_session (or the learner node) writes: rounds.csv (one row a round, read by
column name; an empty field is unknown) and, once the session is over, summary.json. A session that is still
running (no summary.json yet, rounds.csv growing) is plotted as far as it has got; a last line without its newline
(being written) is left out. Panels, per round: survivors of the members, label agreement, mean disagreement of
the asked batch, false labels per batch (where the task has a ground truth), the rollout and training times, and
the evaluation (ground-truth return of the learned reward's planner every eval_every rounds, the final learned and
oracle returns at the last round; for a task without a ground truth the learned reward's own return instead).

The table mode draws a results CSV (error,method,seeds,mean,std,oracle,fraction,pearson,wall_s; error in percent)
as a grouped bar chart of the fraction of the oracle's return, mean/oracle with std/oracle as error bars;
`--paper METHOD:ERROR=FRACTION` (repeatable) marks a published fraction of the oracle on that method's bar
(bench/table.py passes the paper's values of the methods it has them for).

Bad input (no session, an empty or malformed rounds.csv, summary.json or table) exits with status 2 and a line
naming the file, and writes nothing. Prints the path written unless --quiet.
"""
import argparse
import csv
import json
import math
import os
import re
import sys
import tempfile

# figure sizes (inches) and resolution: a session figure is 1500 x 1100 pixels, a table figure 1000 x 600
SESSION_FIGSIZE = (15.0, 11.0)
TABLE_FIGSIZE = (10.0, 6.0)
DPI = 100
NAN = float("nan")
# rounds.csv columns without which a file is not a session's rounds.csv; the others may be missing (older files)
REQUIRED_ROUND_COLUMNS = ("round", "survivors", "label_agreement", "mean_disagreement")
PLOTTED_ROUND_COLUMNS = REQUIRED_ROUND_COLUMNS + (
    "false_labels", "t_rollout", "t_train", "eval_return", "eval_learned_reward")
TABLE_COLUMNS = ("error", "method", "mean", "std", "oracle", "fraction")


class InputError(Exception):
    """Bad input: the message names the file; the program exits with status 2."""


def parse_number(text, path, line, column):
    if text is None:
        raise InputError("%s: line %d: too few fields (no '%s')" % (path, line, column))
    text = text.strip()
    if text == "":
        return NAN
    try:
        return float(text)
    except ValueError:
        raise InputError("%s: line %d: '%s' is not a number ('%s')" % (path, line, column, text)) from None


def read_lines(path, drop_partial=False):
    """The file's lines; with drop_partial, less a last one without its newline (a running session writing it)."""
    try:
        with open(path, newline="") as f:
            text = f.read()
    except FileNotFoundError:
        raise InputError("%s: not found" % path) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read (%s)" % (path, e)) from None
    lines = text.splitlines(keepends=True)
    if drop_partial and lines and not lines[-1].endswith("\n"):
        lines.pop()
    return lines


def check_header(reader, path, required):
    if reader.fieldnames is None:
        raise InputError("%s: empty" % path)
    missing = [c for c in required if c not in reader.fieldnames]
    if missing:
        raise InputError("%s: no column %s in the header" % (path, ", ".join("'%s'" % c for c in missing)))


def check_row_width(row, path, line):
    if None in row:
        raise InputError("%s: line %d: more fields than the header" % (path, line))


def read_rounds(path):
    """rounds.csv as {column: [float per round]} for the plotted columns (NaN: empty or no such column)."""
    reader = csv.DictReader(read_lines(path, drop_partial=True))
    check_header(reader, path, REQUIRED_ROUND_COLUMNS)
    present = [c for c in PLOTTED_ROUND_COLUMNS if c in reader.fieldnames]
    cols = {c: [] for c in PLOTTED_ROUND_COLUMNS}
    for row in reader:
        line = reader.line_num
        check_row_width(row, path, line)
        if any(v is None for v in row.values()):
            raise InputError("%s: line %d: fewer fields than the header" % (path, line))
        for c in PLOTTED_ROUND_COLUMNS:
            cols[c].append(parse_number(row[c], path, line, c) if c in present else NAN)
        if math.isnan(cols["round"][-1]):
            raise InputError("%s: line %d: no round number" % (path, line))
    if not cols["round"]:
        raise InputError("%s: no rounds yet (header only)" % path)
    return cols


def read_summary(path):
    """summary.json as a dict, None when there is none (the session is still running)."""
    try:
        with open(path) as f:
            s = json.load(f)
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise InputError("%s: not a summary (%s)" % (path, e)) from None
    if not isinstance(s, dict):
        raise InputError("%s: not a summary (not a JSON object)" % path)
    return s


def read_log_settings(path):
    """task/method/teacher/gamma/seed/M from the first 'task=...' line of a session.log (a running session)."""
    try:
        with open(path, errors="replace") as f:
            for _, line in zip(range(20), f):
                if "task=" in line:
                    return dict(re.findall(r"(\w+)=(\S+)", line))
    except OSError:
        pass
    return {}


def number(v):
    """A summary value as a float (null, absent or not a number: NaN)."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else NAN


class Session:
    def __init__(self, directory, label):
        if not os.path.isdir(directory):
            raise InputError("%s: not a directory" % directory)
        rounds_path = os.path.join(directory, "rounds.csv")
        if not os.path.exists(rounds_path):
            raise InputError("%s: not found (is %s a session directory?)" % (rounds_path, directory))
        self.dir = directory
        self.label = label or os.path.basename(os.path.normpath(directory))
        self.rounds = read_rounds(rounds_path)
        self.summary = read_summary(os.path.join(directory, "summary.json"))
        self.log = {} if self.summary else read_log_settings(os.path.join(directory, "session.log"))
        members = number((self.summary or {}).get("members"))
        if math.isnan(members):
            members = log_number(self.log.get("M"))
        if math.isnan(members):
            members = max((v for v in self.rounds["survivors"] if not math.isnan(v)), default=NAN)
        self.members = members

    def setting(self, key):
        if self.summary and self.summary.get(key) is not None:
            return self.summary[key]
        return self.log.get(key)

    def settings(self):
        """'task, method, gamma G, teacher T, seed S' as far as they are known ('' when none is)."""
        parts = []
        for key, form in (("task", "%s"), ("method", "%s"), ("gamma", "gamma %s"), ("teacher", "teacher %s"),
                          ("seed", "seed %s")):
            v = self.setting(key)
            if v is not None:
                parts.append(form % (("%g" % v) if isinstance(v, float) else v))
        return ", ".join(parts)

    def state(self):
        n = len(self.rounds["round"])
        return ("%d rounds" % n) if self.summary else ("running: %d rounds so far" % n)

    def title(self):
        return "%s  (%s)" % (self.settings() or self.label, self.state())

    def last_round(self):
        return self.rounds["round"][-1]

    def final(self, key):
        """A number from summary.json (NaN: no summary, null or absent)."""
        return number((self.summary or {}).get(key))

    def has_truth(self):
        """False for a task without a ground truth, True with one, None while it is not known."""
        if self.summary is not None:
            if isinstance(self.summary.get("ground_truth"), bool):
                return self.summary["ground_truth"]
            return not (math.isnan(self.final("learned_return")) and math.isnan(self.final("oracle_return")))
        return True if has_values(self.rounds["eval_return"]) else None

    def eval_kind(self):
        """'truth' (ground-truth returns), 'learned reward' (no ground truth: the learned reward's own return)
        or None (not evaluated yet)."""
        truth = self.has_truth()
        if truth:
            return "truth"
        if truth is False or has_values(self.rounds["eval_learned_reward"]):
            return "learned reward"
        return None

    def result(self):
        """One line: the final evaluation from summary.json."""
        if self.summary is None:
            return "no summary.json yet"
        if not self.has_truth():
            return "no ground truth: learned-reward return %s, label agreement %s" % (
                fmt(self.final("learned_reward_return")), fmt(self.final("label_agreement"), "%.3f"))
        return "learned return %s / oracle %s = %s of oracle, pearson %s" % (
            fmt(self.final("learned_return")), fmt(self.final("oracle_return")),
            fmt(self.final("fraction_of_oracle"), "%.3f"), fmt(self.final("pearson"), "%.3f"))


def log_number(text):
    """A number from session.log (absent or not a number: NaN)."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return NAN


def has_values(values):
    return any(not math.isnan(v) for v in values)


def plot_points(ax, xs, ys, **kw):
    """A line through the known points only (an unknown value neither breaks the line nor draws)."""
    pts = [(x, y) for x, y in zip(xs, ys) if not math.isnan(y)]
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], **kw)
    return bool(pts)


def style_legend(ax, entries):
    """A legend of line styles (black), the colours being the sessions'."""
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color="0.2", **kw) for _, kw in entries]
    ax.legend(handles, [name for name, _ in entries], fontsize=8, loc="best")


def fmt(v, spec="%.4g"):
    return "n/a" if math.isnan(v) else spec % v


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display), with titles at a fixed height (placing them by the
    tick labels' extents takes longer than drawing the rest)."""
    import matplotlib
    matplotlib.use("Agg")
    matplotlib.rcParams["axes.titley"] = 1.0
    import matplotlib.pyplot as plt
    return plt


def plot_sessions(sessions, out):
    plt = pyplot()
    fig, axes = plt.subplots(3, 2, figsize=SESSION_FIGSIZE, dpi=DPI, sharex=True)
    (ax_surv, ax_agree), (ax_dis, ax_false), (ax_time, ax_eval) = axes
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for s, c in zip(sessions, colours * len(sessions)):
        s.colour = c
        r, x = s.rounds, s.rounds["round"]
        plot_points(ax_surv, x, r["survivors"], color=c, drawstyle="steps-post", label=s.label)
        if not math.isnan(s.members):
            ax_surv.axhline(s.members, color=c, linestyle=":", linewidth=1)
        plot_points(ax_agree, x, r["label_agreement"], color=c)
        if not math.isnan(s.final("label_agreement")):
            ax_agree.plot([s.last_round()], [s.final("label_agreement")], marker="*", markersize=12, color=c)
        plot_points(ax_dis, x, r["mean_disagreement"], color=c)
        plot_points(ax_false, x, r["false_labels"], color=c, marker=".", drawstyle="steps-mid")
        plot_points(ax_time, x, r["t_rollout"], color=c, linestyle="-")
        plot_points(ax_time, x, r["t_train"], color=c, linestyle="--")

    ax_surv.set_title("survivors (dotted: members)")
    ax_surv.set_ylabel("members")
    top = max((s.members for s in sessions if not math.isnan(s.members)), default=1.0)
    ax_surv.set_ylim(0, top * 1.08 + 0.5)
    ax_agree.set_title("label agreement (star: summary)")
    ax_dis.set_title("mean disagreement of the asked batch")
    for ax in (ax_agree, ax_dis):
        ax.set_ylim(-0.02, 1.02)
    ax_false.set_title("false labels per batch")
    most_false = max((v for s in sessions for v in s.rounds["false_labels"] if not math.isnan(v)), default=None)
    if most_false is None:
        note(ax_false, "unknown (no ground truth)")
    else:
        from matplotlib.ticker import MaxNLocator
        ax_false.set_ylim(-0.2, most_false + 1)
        ax_false.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax_time.set_title("stage times per round")
    ax_time.set_ylabel("s")
    if any(v > 0 for s in sessions for c in ("t_rollout", "t_train") for v in s.rounds[c]):
        from matplotlib.ticker import FuncFormatter, NullLocator
        ax_time.set_yscale("log")
        # plain decade labels, no minor ticks: the default's mathtext labels take longer than the rest of a panel
        ax_time.yaxis.set_major_formatter(FuncFormatter(lambda v, _: "%g" % v))
        ax_time.yaxis.set_minor_locator(NullLocator())
    style_legend(ax_time, [("rollouts", {"linestyle": "-"}), ("training", {"linestyle": "--"})])
    plot_evaluation(ax_eval, sessions)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("round")
    if len(sessions) == 1:
        fig.suptitle(sessions[0].title(), fontsize=13)
        notes = [sessions[0].result()]
    else:
        fig.suptitle("%d sessions" % len(sessions), fontsize=13)
        ax_surv.legend(fontsize=8, loc="lower left")
        notes = ["%s: %s. %s" % (s.label, " ".join(filter(None, (s.settings(), "(%s)" % s.state()))), s.result())
                 for s in sessions]
    fig.text(0.01, 0.005, "\n".join(notes), fontsize=8, va="bottom", ha="left", family="monospace")
    fig.subplots_adjust(left=0.06, right=0.94, top=0.93, hspace=0.25, wspace=0.2,
                        bottom=0.06 + 0.014 * len(notes))
    save(fig, out)


def plot_evaluation(ax, sessions):
    """The ground-truth return every eval_every rounds, the final learned return (star) and the oracle's
    (dashed); for a session without a ground truth the learned reward's own return (squares, the final one a
    cross), on an axis of its own on the right when sessions with a ground truth share the panel."""
    truth = [s for s in sessions if s.eval_kind() == "truth"]
    own = [s for s in sessions if s.eval_kind() == "learned reward"]
    ax.set_title("evaluation")
    ax.set_ylabel("ground-truth return" if truth or not own else "learned-reward return")
    for s in truth:
        plot_points(ax, s.rounds["round"], s.rounds["eval_return"], color=s.colour, marker="o", markersize=4)
        if not math.isnan(s.final("learned_return")):
            ax.plot([s.last_round()], [s.final("learned_return")], marker="*", markersize=14, color=s.colour)
        if not math.isnan(s.final("oracle_return")):
            ax.axhline(s.final("oracle_return"), color=s.colour, linestyle="--", linewidth=1.2)
    ax_own = ax
    if truth and own:
        ax_own = ax.twinx()
        ax_own.set_ylabel("learned-reward return (no ground truth)")
    for s in own:
        plot_points(ax_own, s.rounds["round"], s.rounds["eval_learned_reward"], color=s.colour, marker="s",
                    markersize=4, linestyle=":", fillstyle="none")
        if not math.isnan(s.final("learned_reward_return")):
            ax_own.plot([s.last_round()], [s.final("learned_reward_return")], marker="P", markersize=12,
                        color=s.colour)
    entries = []
    if truth:
        entries += [("ground-truth return (every eval_every rounds)", {"marker": "o"}),
                    ("final learned return", {"linestyle": "none", "marker": "*", "markersize": 12}),
                    ("oracle return", {"linestyle": "--"})]
    if own:
        entries += [("learned-reward return" + (" (right axis)" if truth else ""),
                     {"linestyle": ":", "marker": "s", "fillstyle": "none"}),
                    ("final learned-reward return", {"linestyle": "none", "marker": "P", "markersize": 10})]
    if ax_own is not ax:  # the legend (on the left axis) above the right axis' lines, placed clear of its own
        ax.set_zorder(ax_own.get_zorder() + 1)
        ax.patch.set_visible(False)
    if entries:
        style_legend(ax, entries)
    else:
        note(ax, "not evaluated yet")


def note(ax, text):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


def read_table(path):
    reader = csv.DictReader(read_lines(path))
    check_header(reader, path, TABLE_COLUMNS)
    rows = []
    for row in reader:
        line = reader.line_num
        check_row_width(row, path, line)
        method = (row.get("method") or "").strip()
        if not method:
            raise InputError("%s: line %d: no method" % (path, line))
        vals = {c: parse_number(row.get(c), path, line, c) for c in TABLE_COLUMNS if c != "method"}
        if math.isnan(vals["error"]):
            raise InputError("%s: line %d: no error rate" % (path, line))
        vals["method"] = method
        rows.append(vals)
    if not rows:
        raise InputError("%s: no rows" % path)
    return rows


def parse_paper(specs):
    """{(method, error): fraction} from METHOD:ERROR=FRACTION strings; InputError naming a bad one."""
    paper = {}
    for spec in specs or []:
        m = re.fullmatch(r"([^:=\s]+):([0-9.]+)=([0-9.eE+-]+)", spec.strip())
        try:
            key, value = (m.group(1), float(m.group(2))), float(m.group(3))
        except (AttributeError, ValueError):
            key, value = None, NAN
        if key is None or not math.isfinite(value) or value < 0:
            raise InputError("--paper %s: expected METHOD:ERROR=FRACTION, e.g. hsbc-ref:20=0.88" % spec)
        paper[key] = value
    return paper


def bar_order(rows, order=()):
    """The methods of a table's rows as its bars follow each other: those named in `order` first, in that order, then
    the others in the order the rows name them."""
    present = list(dict.fromkeys(r["method"] for r in rows))
    return [m for m in dict.fromkeys(order) if m in present] + [m for m in present if m not in order]


def plot_table(path, out, paper=None, order=()):
    paper = paper or {}
    rows = read_table(path)
    plt = pyplot()
    errors = sorted({r["error"] for r in rows})
    methods = bar_order(rows, order)
    fig, ax = plt.subplots(figsize=TABLE_FIGSIZE, dpi=DPI)
    width = 0.8 / len(methods)
    tops = []
    marked = False  # one legend entry for the paper's markers
    for j, m in enumerate(methods):
        xs, hs, es, px, py = [], [], [], [], []
        for i, e in enumerate(errors):
            r = next((r for r in rows if r["method"] == m and r["error"] == e), None)
            if r is None:
                continue
            if not math.isnan(r["oracle"]) and r["oracle"] != 0 and not math.isnan(r["mean"]):
                h, err = r["mean"] / r["oracle"], r["std"] / abs(r["oracle"])
            else:
                h, err = r["fraction"], NAN
            if math.isnan(h):
                continue
            xs.append(i - 0.4 + width * (j + 0.5))
            hs.append(h)
            es.append(0.0 if math.isnan(err) else err)
            if (m, e) in paper:
                px.append(xs[-1])
                py.append(paper[(m, e)])
        ax.bar(xs, hs, width * 0.92, yerr=es, capsize=3, label=m)
        if px:
            ax.plot(px, py, linestyle="none", marker="D", markersize=6, markerfacecolor="white",
                    markeredgecolor="black", label=None if marked else "paper", zorder=3)
            marked = True
        tops += [h + e for h, e in zip(hs, es)] + py
        marks = dict(zip(px, py))
        for x, h, e in zip(xs, hs, es):  # the value above its error bar (and above the paper's marker)
            top = max(h + e, marks.get(x, 0.0))
            ax.annotate("%.2f" % h, (x, top), xytext=(0, 6 if x in marks else 2), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7)
    ax.axhline(1.0, color="0.3", linestyle="--", linewidth=1)
    ax.set_ylim(0, 1.15 * max([1.0] + tops))  # room for the values and the legend above the oracle's line
    ax.set_xticks(range(len(errors)))
    ax.set_xticklabels(["%g %%" % e for e in errors])
    ax.set_xlabel("label error rate")
    ax.set_ylabel("fraction of oracle return")
    task = os.path.basename(path)
    task = task[:-len("_table.csv")] if task.endswith("_table.csv") else os.path.splitext(task)[0]
    ax.set_title("%s: learned / oracle return (mean, error bars std, over seeds)" % task)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(title="method", fontsize=9, ncol=len(methods) + (1 if marked else 0), loc="upper center")
    fig.tight_layout()
    save(fig, out)


def save(fig, out):
    """Writes the PNG through a temporary file, so the output is whole or not there."""
    directory = os.path.dirname(os.path.abspath(out))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(out) + ".", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})  # fast; the size hardly grows
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise


def check_output(out):
    directory = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(directory):
        raise InputError("%s: no such directory for the output" % directory)
    if os.path.isdir(out):
        raise InputError("%s: is a directory, not an output file" % out)


def main(argv=None):
    p = argparse.ArgumentParser(description="Plot a learning session's curves, several overlaid, or a results "
                                "table's fraction of oracle.")
    p.add_argument("dirs", nargs="*", metavar="DIR", help="session directories (rounds.csv, summary.json)")
    p.add_argument("-o", "--output", metavar="OUT.png",
                   help="output PNG (default: DIR/learning_curve.png for one session, ./comparison.png for "
                        "several, the table's path with .png for --table)")
    p.add_argument("--label", nargs="+", metavar="NAME", help="legend names, one per DIR (default: the "
                   "directory names)")
    p.add_argument("--table", metavar="CSV", help="draw a results table CSV instead")
    p.add_argument("--paper", action="append", metavar="METHOD:ERROR=FRACTION",
                   help="--table: a published fraction of the oracle, marked on that method's bar (repeatable)")
    p.add_argument("--methods", metavar="M1,M2,...", help="--table: the bars' order (methods not named follow, in "
                   "the CSV's order)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    a = p.parse_args(argv)
    if a.table and a.dirs:
        p.error("--table takes no session directories")
    if a.paper and not a.table:
        p.error("--paper goes with --table")
    if a.methods and not a.table:
        p.error("--methods goes with --table")
    if not a.table and not a.dirs:
        p.error("give a session directory or --table CSV")
    if a.label and len(a.label) != len(a.dirs):
        p.error("--label: %d names for %d directories" % (len(a.label), len(a.dirs)))
    try:
        if a.table:
            out = a.output or os.path.splitext(a.table)[0] + ".png"
            paper = parse_paper(a.paper)
            check_output(out)
            plot_table(a.table, out, paper, a.methods.split(",") if a.methods else ())
        else:
            labels = a.label or [None] * len(a.dirs)
            sessions = [Session(d, l) for d, l in zip(a.dirs, labels)]
            if a.output:
                out = a.output
            elif len(sessions) == 1:
                out = os.path.join(a.dirs[0], "learning_curve.png")
            else:
                out = "comparison.png"
            check_output(out)
            plot_sessions(sessions, out)
    except InputError as e:
        print("plot_session.py: error: %s" % e, file=sys.stderr)
        return 2
    if not a.quiet:
        print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
