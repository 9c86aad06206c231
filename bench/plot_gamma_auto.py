#!/usr/bin/python3
"""gamma auto's estimate of the share of false labels against the truth, round by round, one panel per session.

  bench/plot_gamma_auto.py SESSION_DIR... --out bench/results/gamma_auto_estimate.png

Each SESSION_DIR is a session run with gamma=auto (its rounds.csv has the noise_estimate, noise_upper and gamma
columns). A panel shows the estimate, its upper bound, the gamma in force (allowed misfits per batch / N) and the
true share of false labels so far (false_labels over answers, counted by the session from the ground truth). The
panel's title is the session's teacher (summary.json, or its session.log while it runs). Also prints a table:
per session, the last round's estimate, bound and gamma against the truth.
"""
import argparse
import csv
import json
import os
import sys


def load(d):
    rows = []
    with open(os.path.join(d, "rounds.csv")) as f:
        for r in csv.DictReader(f):
            rows.append(r)
    if not rows or "noise_estimate" not in rows[0]:
        raise ValueError("%s: rounds.csv has no noise_estimate column (a session of an older build?)" % d)
    teacher = ""
    try:
        with open(os.path.join(d, "summary.json")) as f:
            teacher = json.load(f).get("teacher", "")
    except (OSError, ValueError):
        try:
            with open(os.path.join(d, "session.log")) as f:
                for line in f:
                    if "teacher=" in line:
                        teacher = line.split("teacher=")[1].split()[0]
                        break
        except OSError:
            pass
    out = {"round": [], "estimate": [], "upper": [], "gamma": [], "truth": [], "teacher": teacher or d}
    false, answered = 0, 0
    for r in rows:
        if r["false_labels"] == "" or r["noise_estimate"] == "":
            continue
        false += int(r["false_labels"])
        answered += int(r["answered"])
        out["round"].append(int(r["round"]) + 1)
        out["estimate"].append(float(r["noise_estimate"]))
        out["upper"].append(float(r["noise_upper"]))
        out["gamma"].append(float(r["gamma"]))
        out["truth"].append(false / answered if answered else float("nan"))
    if not out["round"]:
        raise ValueError("%s: no round with an estimate and a ground truth" % d)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sessions", nargs="+")
    ap.add_argument("--out", default="gamma_auto_estimate.png")
    a = ap.parse_args()
    try:
        data = [load(d) for d in a.sessions]
    except (OSError, ValueError) as e:
        sys.exit("plot_gamma_auto: %s" % e)
    print("| session | teacher | rounds | true share | estimate | upper bound | gamma in force |")
    print("|---|---|---|---|---|---|---|")
    for d, s in zip(a.sessions, data):
        print("| %s | `%s` | %d | %.3f | %.3f | %.3f | %.1f |" % (d, s["teacher"], s["round"][-1], s["truth"][-1],
                                                              s["estimate"][-1], s["upper"][-1], s["gamma"][-1]))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(data)
    cols = min(n, 4)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.9 * rows), squeeze=False, sharey=True)
    for i, s in enumerate(data):
        ax = axes[i // cols][i % cols]
        ax.plot(s["round"], s["truth"], color="black", lw=2, label="true share")
        ax.plot(s["round"], s["estimate"], color="tab:blue", label="estimate")
        ax.plot(s["round"], s["upper"], color="tab:blue", ls="--", lw=1, label="upper bound")
        ax.step(s["round"], s["gamma"], where="post", color="tab:red", lw=1, label="gamma in force")
        ax.set_title(s["teacher"], fontsize=10)
        ax.set_xlabel("round")
        ax.set_ylim(0, 0.8)
        ax.grid(alpha=0.3)
        if i % cols == 0:
            ax.set_ylabel("share of labels")
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].axis("off")
    axes[0][0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print("wrote %s" % a.out)


if __name__ == "__main__":
    main()
