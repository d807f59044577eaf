"""The README and docs/*.md: every relative link and picture resolves (file and #heading), the
README stays short and shows the test command CI runs."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code (links there are not links)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def _anchors(path: Path) -> set:
    """The anchors GitHub gives the headings of ``path``."""
    out = set()
    for line in _prose(path.read_text(encoding="utf-8")).splitlines():
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            title = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower())
            out.add(title.replace(" ", "-"))
    return out


def _links(path: Path):
    return [t for t in LINK.findall(_prose(path.read_text(encoding="utf-8")))
            if not re.match(r"[a-z]+:", t)]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc):
    bad = []
    for target in _links(doc):
        file, _, anchor = target.partition("#")
        dest = (doc.parent / file).resolve() if file else doc
        if not dest.is_file():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not bad, f"{doc.relative_to(ROOT)}: " + "; ".join(bad)


def test_link_check_sees_links_and_skips_code():
    text = "See [a](docs/A.md#x) and ![p](p.png), [web](https://x.org)\n```\n[no](code.md)\n```\n`[no](span.md)`"
    assert LINK.findall(_prose(text)) == ["docs/A.md#x", "p.png", "https://x.org"]


def test_every_doc_is_reachable_from_the_readme():
    seen, todo = set(), [(ROOT / "README.md").resolve()]
    while todo:
        doc = todo.pop()
        if doc in seen or doc.suffix != ".md" or not doc.is_file():
            continue
        seen.add(doc)
        todo += [(doc.parent / t.partition("#")[0]).resolve() for t in _links(doc) if t.partition("#")[0]]
    missing = [p.name for p in DOCS if p.resolve() not in seen]
    assert not missing, f"docs no link from README.md leads to: {missing}"


def test_readme_is_short_and_shows_the_ci_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) < 200
    command = re.search(r"^exec (.+)$", (ROOT / ".ci" / "run").read_text(encoding="utf-8"), re.M).group(1)
    assert command.strip() in readme


def test_the_python_api_example_runs():
    """docs/DEVELOPING.md's Python API example, as written, on three sample takes."""
    text = (ROOT / "docs" / "DEVELOPING.md").read_text(encoding="utf-8")
    code = re.search(r"^## Python API.*?^```python\n(.*?)^```", text, re.S | re.M).group(1)
    paths = [str(p) for p in sorted((ROOT / "sample_bvh").glob("take_*.bvh"))[:3]]
    scope = {"paths": paths, "print": lambda *a, **k: None}
    exec(compile(code, "DEVELOPING.md", "exec"), scope)
    assert scope["result"].smoothed.shape[1:] == (20, 4)
