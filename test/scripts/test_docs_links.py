#!/usr/bin/python3
"""The user guide's links: every relative link in README.md, docs/*.md and bench/README.md names a file of the
repository, and a link to a heading (`page.md#anchor`) names a heading of that page (GitHub's anchors). Links that
leave the repository (the project's shared spec, web pages) are not checked.

    /usr/bin/python3 test/scripts/test_docs_links.py     (or through nosetests)
"""
import glob
import os
import re
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^\s*```")


def anchor(heading):
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def headings(path):
    out, fenced = set(), False
    with open(path, encoding="utf-8") as f:
        for line in f:
            if FENCE.match(line):
                fenced = not fenced
            m = None if fenced else re.match(r"#+ (.*)", line)
            if m:
                out.add(anchor(m.group(1)))
    return out


def broken_links(page, root=ROOT):
    """(link, why) for each link of `page` that does not resolve inside `root`."""
    bad, known = [], {}  # known: each linked page's headings, read once
    with open(page, encoding="utf-8") as f:
        text = f.read()
    for link in LINK.findall(text):
        if re.match(r"[a-z]+:", link):
            continue  # http:, https:, mailto:
        path, _, frag = link.partition("#")
        target = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
        if os.path.relpath(target, root).startswith(".."):
            continue  # outside the repository (../shared/spec/hsbc.md)
        if not os.path.exists(target):
            bad.append((link, "no such file"))
        elif frag and target.endswith(".md"):
            if target not in known:
                known[target] = headings(target)
            if frag not in known[target]:
                bad.append((link, "no heading '%s' in %s" % (frag, os.path.relpath(target, root))))
    return bad


def guide_pages(root=ROOT):
    return [os.path.join(root, "README.md"), os.path.join(root, "bench", "README.md")] + sorted(
        glob.glob(os.path.join(root, "docs", "*.md")))


class DocsLinks(unittest.TestCase):
    def test_every_link_of_the_guide_resolves(self):
        pages = guide_pages()
        self.assertGreaterEqual(len(pages), 6)  # README, bench/README and the docs pages
        bad = ["%s: (%s) %s" % (os.path.relpath(p, ROOT), link, why) for p in pages for link, why in broken_links(p)]
        self.assertEqual(bad, [])

    def test_a_broken_link_or_anchor_is_found(self):
        with tempfile.TemporaryDirectory(prefix="hsbc_links_") as root:
            os.makedirs(os.path.join(root, "docs"))
            with open(os.path.join(root, "docs", "a.md"), "w") as f:
                f.write("# Page A\n\n## The session directory\n\n```\n# not a heading\n```\n")
            page = os.path.join(root, "README.md")
            with open(page, "w") as f:
                f.write("[ok](docs/a.md#the-session-directory) [self](#top) [gone](docs/b.md) "
                        "[anchor](docs/a.md#crash-and-resume) [fenced](docs/a.md#not-a-heading) "
                        "[outside](../shared/spec/hsbc.md) [web](https://example.org/x)\n\n# Top\n")
            self.assertEqual(broken_links(page, root),
                             [("docs/b.md", "no such file"),
                              ("docs/a.md#crash-and-resume", "no heading 'crash-and-resume' in docs/a.md"),
                              ("docs/a.md#not-a-heading", "no heading 'not-a-heading' in docs/a.md")])

    def test_anchors_are_githubs(self):
        self.assertEqual(anchor("Where we differ from the reference, on purpose"),
                         "where-we-differ-from-the-reference-on-purpose")
        self.assertEqual(anchor("Planners, teachers, learners"), "planners-teachers-learners")
        self.assertEqual(anchor("gamma auto"), "gamma-auto")


if __name__ == "__main__":
    unittest.main()
