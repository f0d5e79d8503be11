"""The published docs come from the same declarations as the validator."""

import re
from pathlib import Path

from povballoon.storyboard import reference_markdown

ROOT = Path(__file__).resolve().parent.parent


def test_reference_doc_is_generated_from_the_descriptors():
    doc = (ROOT / "docs" / "reference.md").read_text(encoding="utf-8")
    assert doc == "# Storyboard reference\n\n" + reference_markdown(), (
        "docs/reference.md is stale: run `make docs` and review the diff")


def test_every_spec_in_specs_is_valid():
    from povballoon.storyboard import load

    specs = sorted((ROOT / "specs").glob("*.yaml"))
    assert (ROOT / "specs" / "puff.yaml") in specs
    for spec in specs:
        load(spec)


# --- the repository explains itself ------------------------------------------------

#: where comments and docs may cite a document: the repository's own files
CITING = ("povballoon", "templates", "tests", "docs", "bench", "specs", "README.md")
#: a citation of a document in docs/, with a section anchor: ``docs/contract.md#burst``
_CITATION = re.compile(r"(?:docs/)?([a-z_]+\.md)#([a-z0-9-]+)")


def _text_files():
    for top in CITING:
        path = ROOT / top
        for p in sorted([path] if path.is_file() else path.rglob("*")):
            if p.is_file() and p.suffix in (".py", ".md", ".yaml", ".j2", ".pov", ".inc", ".js", ".html") \
                    and "node_modules" not in p.parts and "__pycache__" not in p.parts:
                yield p


def _anchors(doc: Path) -> set[str]:
    """GitHub's anchors of a Markdown file's headings: lower case, punctuation dropped, spaces -> '-'."""
    out = set()
    for line in doc.read_text(encoding="utf-8").splitlines():
        m = re.match(r"#{1,6} (.+)", line)
        if m:
            title = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower().replace("`", ""))
            out.add(title.replace(" ", "-"))
    return out


def test_every_cited_section_of_docs_exists():
    anchors = {p.name: _anchors(p) for p in (ROOT / "docs").glob("*.md")}
    missing = []
    for path in _text_files():
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            for doc, anchor in _CITATION.findall(line):
                if doc in anchors and anchor not in anchors[doc]:
                    missing.append(f"{path.relative_to(ROOT)}:{n}: {doc}#{anchor}")
    assert not missing, "citations of sections that do not exist:\n" + "\n".join(missing)
    assert {"the-order-of-deformations", "command-line", "bad-input", "burst"} <= anchors["contract.md"]


def test_nothing_cites_a_document_outside_the_repository():
    # the words are split so that this file does not cite them itself
    outside = re.compile("MIS" + "SION|STYLE" + r"\.md|\.\./sha" + "red")
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}"
             for p in _text_files()
             for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
             if outside.search(line)]
    assert not found, "cite docs/contract.md instead:\n" + "\n".join(found)
