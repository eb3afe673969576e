"""The README's parameter table, generated from the schema (a test keeps them equal).

``python -m zmp_balance.config.readme --update-readme [README.md]`` rewrites it in place.
"""

from __future__ import annotations

import sys
from pathlib import Path

from zmp_balance.config.schema import CONTROLLER, PLANT, SCHEMA, SETPOINT

__all__ = ["markdown_table", "update_readme"]


def markdown_table() -> str:
    """The parameter table in Markdown, one row per parameter."""
    order = (CONTROLLER, PLANT, SETPOINT)
    lines = ["| parameter | default | nodes | description |", "| --- | --- | --- | --- |"]
    for spec in SCHEMA:
        default = spec.default
        if isinstance(default, bool):
            shown = str(default).lower()
        elif isinstance(default, list | tuple):
            shown = "[" + ", ".join(str(x) for x in default) + "]"
        else:
            shown = str(default)
        nodes = ", ".join(n for n in order if n in spec.nodes)
        description = spec.description.replace("|", "\\|")
        if spec.choices:
            description += f" (one of: {', '.join(spec.choices)})"
        if spec.max_value is not None:
            description += f" (at most {spec.max_value:g})"
        lines.append(f"| `{spec.name}` | `{shown}` | {nodes} | {description} |")
    return "\n".join(lines)


def update_readme(path: str | Path) -> bool:
    """Rewrite the generated parameter table of the README at ``path``; True if it changed."""
    path = Path(path)
    text = path.read_text()
    start = text.index("<!-- parameter table")
    start = text.index("\n", start) + 1
    end = text.index("<!-- end parameter table -->")
    new = text[:start] + markdown_table() + "\n" + text[end:]
    path.write_text(new)
    return new != text


if __name__ == "__main__":
    if sys.argv[1:2] == ["--update-readme"]:
        update_readme(sys.argv[2] if len(sys.argv) > 2 else "README.md")
    else:
        print(markdown_table())
