"""A bench's results page (docs/results/NAME.md): its title, command and notes written by a person, then the
bench's output under one heading. A bench rewrites only its output, so the notes on a page survive a rerun."""

from __future__ import annotations

import re
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
OUTPUT_HEADING = "## The bench's output"


def output_section(output: str) -> str:
    """The bench's output under its heading, its own headings one level down (the page's title is the only #)."""
    lines = [re.sub(r"^(#+) ", r"#\1 ", line) for line in output.rstrip("\n").split("\n")]
    return f"{OUTPUT_HEADING}\n\n" + "\n".join(lines) + "\n"


def write_output(name: str, output: str, *, title: str, folder: Path = RESULTS) -> Path:
    """Write a bench's output into its page: replace what follows OUTPUT_HEADING, keep what precedes it (a new
    page gets `title` and nothing else above its output)."""
    path = folder / f"{name}.md"
    text = path.read_text() if path.exists() else f"# {title}\n\n"
    head = text.split(OUTPUT_HEADING, 1)[0] if OUTPUT_HEADING in text else text.rstrip("\n") + "\n\n"
    path.write_text(head + output_section(output))
    return path
