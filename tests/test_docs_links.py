"""The documentation's references resolve: links, anchors, the index and the README's layer map.

Every relative Markdown link in README.md and docs/*.md must name a file that exists and, with a
``#anchor``, a heading of that file (GitHub's anchor rule). docs/README.md must list every docs
page, and the README's layer map must name every module of ``stickslip_mj/`` and
``controllers/`` under its folder, and none that is gone. Text only: no import, no simulation.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

# [text](target) and ![alt](target); the target ends at the first space or ")" (a title after a
# space is allowed). Code spans and fenced blocks are removed first: a link inside code is text.
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.S | re.M)
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)  # http:, https:, mailto:, ...


def markdown_files() -> list[Path]:
    """README.md and every page of docs/."""
    return [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


def _prose(text: str) -> str:
    """The text with fenced code blocks and code spans removed."""
    return CODE_SPAN.sub("", FENCE.sub("", text))


def links(text: str) -> list[str]:
    """The link targets of a Markdown text, outside code."""
    return LINK.findall(_prose(text))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: markup dropped, lower case, punctuation but - and _ dropped,
    spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text stays
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading anchor of a Markdown text, with GitHub's -1, -2 suffixes for repeats."""
    seen: dict[str, int] = {}
    out = set()
    for _, title in HEADING.findall(FENCE.sub("", text)):
        base = slug(title)
        n = seen.get(base, 0)
        out.add(base if n == 0 else f"{base}-{n}")
        seen[base] = n + 1
    return out


def broken_links(path: Path) -> list[str]:
    """The relative links of one Markdown file whose file or anchor does not exist."""
    bad = []
    for target in links(path.read_text(encoding="utf-8")):
        if EXTERNAL.match(target):
            continue
        name, _, anchor = target.partition("#")
        dest = (path.parent / name).resolve() if name else path
        if not dest.exists():
            bad.append(f"{path.relative_to(ROOT)}: {target} (no file {name})")
        elif anchor and dest.suffix == ".md":
            if anchor not in anchors(dest.read_text(encoding="utf-8")):
                bad.append(f"{path.relative_to(ROOT)}: {target} (no heading #{anchor})")
    return bad


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(path):
    assert broken_links(path) == []


def test_the_checker_finds_a_broken_file_and_a_broken_anchor(tmp_path):
    page = tmp_path / "page.md"
    (tmp_path / "other.md").write_text("# Other page\n\n## The `fast` tier (x, y)\n")
    page.write_text(
        "# Page\n\n[ok](other.md#the-fast-tier-x-y) [self](#page) ![fig](missing.png)\n"
        "[bad anchor](other.md#no-such) [web](https://example.org/x.md)\n"
        "`[in code](nowhere.md)`\n\n```\n[in a block](nowhere.md)\n```\n")
    root_before = globals()["ROOT"]
    globals()["ROOT"] = tmp_path  # relative names in the messages
    try:
        bad = broken_links(page)
    finally:
        globals()["ROOT"] = root_before
    assert bad == ["page.md: missing.png (no file missing.png)",
                   "page.md: other.md#no-such (no heading #no-such)"]


def test_github_anchor_rule():
    assert slug("Sections IV and V on model 0.3.0 (moved from the README)") == \
        "sections-iv-and-v-on-model-030-moved-from-the-readme"
    assert slug("Several robots on the physics (`stickslip_mj/closed_loop/team.py`)") == \
        "several-robots-on-the-physics-stickslip_mjclosed_loopteampy"
    assert anchors("## Cost\n\n## Cost\n") == {"cost", "cost-1"}


def test_the_docs_index_lists_every_page():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    listed = {t.partition("#")[0] for t in links(index)}
    pages = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert sorted(pages - listed) == []


def _layer_map() -> dict[str, set[str]]:
    """The README layer map's folders and the module names under each (``name.py`` tokens)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Where to change what", 1)[1]
    block = section.split("```", 2)[1]
    folders: dict[str, set[str]] = {}
    current = None
    for line in block.splitlines():
        if line and not line[0].isspace():
            current = line.split()[0]
            folders[current] = set()
            line = line[len(current):]
        if current is not None:
            folders[current] |= set(re.findall(r"\b([A-Za-z_]\w*\.py)\b", line))
    return folders


FOLDERS = sorted({str(p.parent.relative_to(ROOT)) for p in ROOT.glob("stickslip_mj/**/*.py")}
                 | {"controllers"})


@pytest.mark.parametrize("folder", FOLDERS)
def test_the_layer_map_names_every_module(folder):
    named = _layer_map().get(f"{folder}/")
    assert named is not None, f"README's layer map has no line for {folder}/"
    present = {p.name for p in (ROOT / folder).glob("*.py")}
    assert (sorted(present - named), sorted(named - present)) == ([], [])


def test_the_layer_map_leaves_no_package_out():
    packages = {f"{p.parent.relative_to(ROOT)}/" for p in ROOT.glob("stickslip_mj/**/__init__.py")}
    packages.add("controllers/")
    assert sorted(packages - set(_layer_map())) == []


def test_the_quick_start_is_the_two_commands_and_ci_runs_its_test_command():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## Quick start", 1)[1].split("```", 2)[1]
    commands = [line.split("#")[0].strip() for line in block.splitlines()[1:] if line.strip()]
    assert commands == ["make demo", "make test"]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    steps = [line.strip() for line in ci if line.strip() and not line.lstrip().startswith("#")]
    assert steps[-1] == "make test"  # .ci/run runs the README's test command, last
