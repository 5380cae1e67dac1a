#!/usr/bin/python3
"""docs/results.md is what tools/make_results_doc.py writes from the committed files under data/
now: fails when a summary changed and the page was not regenerated. Also checks that the check
itself bites: a copy of the page with one character changed must be reported stale; and that
every docs/paper.md anchor the page links to is a heading of docs/paper.md."""
import os
import re
import shutil
import subprocess
import sys
import tempfile

root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
script = os.path.join(root, "tools", "make_results_doc.py")
page = os.path.join(root, "docs", "results.md")
sys.path.insert(0, os.path.join(root, "tools"))
import make_results_doc  # noqa: E402


def check(out):
    return subprocess.run([sys.executable, script, "--check", "--out", out],
                          capture_output=True, text=True)


def fail(message, result):
    print("FAILED:", message)
    print(result.stdout, result.stderr)
    sys.exit(1)


with tempfile.TemporaryDirectory() as tmp:
    altered = os.path.join(tmp, "results.md")
    shutil.copy(page, altered)
    with open(altered, "a") as f:
        f.write("x")
    result = check(altered)
    if result.returncode == 0:
        fail("an altered copy of docs/results.md passed --check", result)

# GitHub's anchor of a heading: lower case, punctuation other than '-' dropped, spaces -> '-'.
with open(os.path.join(root, "docs", "paper.md")) as f:
    anchors = {re.sub(r"[^\w\- ]", "", line[3:].strip().lower()).replace(" ", "-")
               for line in f if line.startswith("## ")}
for n, anchor in make_results_doc.PAPER_SECTIONS.items():
    if anchor not in anchors:
        print(f"FAILED: docs/paper.md has no heading with the anchor #{anchor} (section {n})")
        sys.exit(1)

result = check(page)
if result.returncode != 0:
    fail("docs/results.md is stale: run /usr/bin/python3 tools/make_results_doc.py", result)
print("docs/results.md is up to date")
