"""The README's generated parts stay in sync with the code, and its commands exist."""

from __future__ import annotations

import re
from pathlib import Path

from zmp_balance.config.readme import markdown_table

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_parameter_table_matches_the_schema() -> None:
    start = README.index("<!-- parameter table")
    end = README.index("<!-- end parameter table -->")
    table = README[start:end].split("\n", 1)[1].strip()
    assert table == markdown_table(), "run `python -m zmp_balance.config.readme --update-readme`"


def test_images_exist() -> None:
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README)
    assert images, "the README shows figures"
    for image in images:
        assert (ROOT / image).is_file(), image


def test_the_two_fresh_machine_commands_exist() -> None:
    for script in ("scripts/demo.sh", "scripts/test.sh"):
        assert f"bash {script}" in README
        assert (ROOT / script).is_file()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "scripts/test.sh" in ci, "CI must run the README's test command"


def test_no_text_stands_in_the_readme_and_in_docs() -> None:
    """The README is the front door and links to docs/; a paragraph kept in both drifts."""
    def paragraphs(text: str) -> set[str]:
        blocks = (" ".join(b.split()) for b in re.split(r"\n\s*\n", text))
        return {b for b in blocks if len(b) > 200 and not b.startswith("|")}

    ours = paragraphs(README)
    for doc in sorted((ROOT / "docs").glob("*.md")):
        shared = ours & paragraphs(doc.read_text())
        assert not shared, f"{doc.name} repeats README text: {next(iter(shared))[:80]}..."
