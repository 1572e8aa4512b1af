"""The project's markdown points into the repository: every relative link names a file that exists, and every
``#anchor`` a heading of the file it names (GitHub's slugs). The conventions it cites are its own docs/design.md."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _markdown() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "*.md"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    return sorted({ROOT / f for f in listed if (ROOT / f).is_file()} | set((ROOT / "docs").rglob("*.md")))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text())
    return {slug(line.lstrip("#")) for line in text.splitlines() if line.startswith("#")}


def test_slugs_are_githubs():
    assert slug("Run 9 (issue 19, 2026-12-18): the Lift grid") == "run-9-issue-19-2026-12-18-the-lift-grid"
    assert slug("`make demo`") == "make-demo"


@pytest.mark.parametrize("path", _markdown(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(path):
    broken = []
    for target in LINK.findall(FENCE.sub("", path.read_text())):
        if re.match(r"^(https?:|mailto:)", target):
            continue
        file, _, anchor = target.partition("#")
        linked = (path.parent / file).resolve() if file else path
        if not linked.exists():
            broken.append(f"{target}: no {linked}")
        elif anchor and linked.suffix == ".md" and anchor not in anchors(linked):
            broken.append(f"{target}: {linked.name} has no heading #{anchor}")
    assert not broken, f"{path.relative_to(ROOT)}: {broken}"


def test_the_conventions_have_their_home_in_the_repository():
    design = ROOT / "docs" / "design.md"
    for section in ("conventions", "layers-and-their-contracts", "dependency-pins-and-why"):
        assert section in anchors(design)
