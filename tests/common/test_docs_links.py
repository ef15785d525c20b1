"""Every relative link of the README and docs/*.md points at a file or folder of the repository
that exists (a link out of it would break in a clone made elsewhere)."""

import re

import pytest

from conftest import REPO

LINK = re.compile(r"\]\(([^)\s]+)\)")
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_relative_links_resolve(document):
    broken = []
    for target in LINK.findall(document.read_text()):
        if re.match(r"[a-z]+://", target) or target.startswith("#"):
            continue
        path = (document.parent / target.split("#", 1)[0]).resolve()
        if not path.exists() or not path.is_relative_to(REPO.resolve()):
            broken.append(target)
    assert not broken, f"{document.name}: broken links {broken}"
