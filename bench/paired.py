#!/usr/bin/python3
"""Two settings compared seed by seed: the learned return of every session the two trees both hold.

    bench/paired.py A B [--task cartpole] [--name-a "0.9 quantile"] [--name-b "worst batch"]

A and B are session trees as bench/table.py keeps them (<tree>/<task>/<settings>_<condition>/seed<s>/summary.json,
e.g. bench/results/sessions and bench/results/sessions/gamma_auto_q1). For every settings-and-condition directory
that both trees have, prints a Markdown row: the seeds both finished, each side's returns, B minus A per seed and
its mean. A seed-by-seed difference removes the seed's own luck (its start states, its teacher's draws), which
dominates the spread of a row. Exits 2 naming the path when a tree or its task directory is missing.
"""
import argparse
import json
import os
import re
import sys


def returns(tree, task, name):
    out = {}
    d = os.path.join(tree, task, name)
    for entry in os.listdir(d):
        m = re.fullmatch(r"seed(\d+)", entry)
        path = os.path.join(d, entry, "summary.json")
        if m and os.path.isfile(path):
            with open(path) as f:
                out[int(m.group(1))] = json.load(f)["learned_return"]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("a", metavar="A", help="the first session tree")
    p.add_argument("b", metavar="B", help="the second session tree")
    p.add_argument("--task", default="cartpole")
    p.add_argument("--name-a", default="A")
    p.add_argument("--name-b", default="B")
    a = p.parse_args(argv)
    for tree in (a.a, a.b):
        if not os.path.isdir(os.path.join(tree, a.task)):
            print("paired.py: error: %s: no such directory" % os.path.join(tree, a.task), file=sys.stderr)
            return 2
    names = sorted(set(os.listdir(os.path.join(a.a, a.task))) & set(os.listdir(os.path.join(a.b, a.task))))
    print("| settings | seeds | %s, per seed | %s, per seed | %s minus %s, per seed | mean difference |" % (
        a.name_a, a.name_b, a.name_b, a.name_a))
    print("|---|---|---|---|---|---|")
    for name in names:
        ra, rb = returns(a.a, a.task, name), returns(a.b, a.task, name)
        seeds = sorted(set(ra) & set(rb))
        if not seeds:
            continue
        diff = [rb[s] - ra[s] for s in seeds]
        print("| %s | %s | %s | %s | %s | %+.1f |" % (
            name, " ".join(map(str, seeds)), " ".join("%.0f" % ra[s] for s in seeds),
            " ".join("%.0f" % rb[s] for s in seeds), " ".join("%+.0f" % d for d in diff), sum(diff) / len(diff)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
