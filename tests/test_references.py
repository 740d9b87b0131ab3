"""References in the code and the pages: every docs page the code names exists, and no issue
numbers or files outside the repository are cited."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_docs_page_the_code_names_exists_and_no_history_is_cited():
    """Docstrings and comments name pages that exist; code and page titles cite no issue
    numbers and no files outside the repository (history belongs in git and CHANGELOG.md)."""
    cited, history = [], []
    trees = ("optcoord", "verify", "studies", "tests", "benchmarks", "tools")
    for path in [p for tree in trees for p in (ROOT / tree).rglob("*.py")] + [ROOT / "README.md"]:
        text = path.read_text()
        cited += [(path, page) for page in re.findall(r"docs/[A-Za-z_-]+\.md", text)]
        if path.name != "test_references.py":
            history += [(path, m) for m in re.findall(r"[Ii]ssue #?\d+|DESIGN\.md|STYLE\.md", text)]
    for page in (ROOT / "docs").glob("*.md"):
        text = page.read_text()
        titles = [line for line in text.splitlines() if line.startswith("#")]
        history += [(page, t) for t in titles if re.search(r"[Ii]ssue #?\d+", t)]
        history += [(page, m) for m in re.findall(r"DESIGN\.md|STYLE\.md", text)]
    assert [(p, c) for p, c in cited if not (ROOT / c).is_file()] == []
    assert history == []
