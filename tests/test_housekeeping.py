"""Everyday commands leave the work tree as it was."""
import subprocess
from pathlib import Path

from tools import emulate

REPO = Path(__file__).resolve().parents[1]


def test_make_emulate_writes_its_plot_where_git_does_not_track_it():
    png = Path(emulate.DEFAULT_PNG)
    assert png.is_relative_to(REPO)
    r = subprocess.run(["git", "check-ignore", "-q", str(png)], cwd=REPO)
    assert r.returncode == 0, "%s is not ignored: make emulate would dirty the tree" % png


def test_code_and_docs_cite_sources_a_clone_can_read():
    """Notes under ../shared/research are not part of a user's clone: cite the upstream file@tag."""
    out = subprocess.run(["git", "grep", "-n", "shared/research", "--", "*.py", "*.md"],
                         cwd=REPO, capture_output=True, text=True).stdout
    hits = [line for line in out.splitlines() if not line.startswith("tests/test_housekeeping.py")]
    assert not hits, "\n".join(hits)


#: the largest source file a reader should have to hold in mind (issue 15); tests and data aside
MAX_LINES = 450
SOURCE = ("*.py", "*.c", "*.h", "*.sh", "Makefile", ".ci/run")


def test_no_source_file_outside_tests_is_over_450_lines():
    names = subprocess.run(["git", "ls-files", "--", *SOURCE], cwd=REPO, capture_output=True,
                           text=True, check=True).stdout.split()
    long = []
    for name in names:
        if name.startswith("tests/") or not (REPO / name).is_file():
            continue
        with open(REPO / name, encoding="utf-8") as fh:
            n = sum(1 for _ in fh)
        if n > MAX_LINES:
            long.append("%s: %d lines" % (name, n))
    assert not long, "over %d lines (split along a seam): %s" % (MAX_LINES, ", ".join(long))
