"""The generated sections of docs/results.md that ``quad compare`` and the studies write: their markers, the
in-place replacement of a section, markdown tables, and writes a reader never sees half done."""

from __future__ import annotations

import subprocess
from collections.abc import Sequence
from pathlib import Path

REPO_DIR = Path(__file__).resolve().parents[3]  # src/quad_studies/quad_studies/results_doc.py -> the repository
DOCS_DIR = REPO_DIR / "docs"
RESULTS_FILE = "results.md"
BEGIN_MARKER = "<!-- quad compare: generated section, begin (scripts/quad compare --update-docs rewrites it) -->"
END_MARKER = "<!-- quad compare: generated section, end -->"
HELD_OUT_MARKERS = ("<!-- quad compare --distribution: generated section, begin (quad compare --distribution ... "
                    "--update-docs rewrites it) -->", "<!-- quad compare --distribution: generated section, end -->")


class CompareError(ValueError):
    """Bad input to ``quad compare``: nothing was run and nothing written."""


def replace_section(text: str, body: str, markers: tuple[str, str] = (BEGIN_MARKER, END_MARKER)) -> str:
    """``text`` with the generated section replaced by ``body`` (markers kept), or appended after a blank
    line when ``text`` has neither marker. A marker that is missing its partner, repeated, or out of
    order raises CompareError: the file is then left for a person to fix, never guessed at. ``markers``:
    the paper comparison's (default) or the held-out comparison's (:data:`HELD_OUT_MARKERS`)."""
    begin_marker, end_marker = markers
    begins, ends = text.count(begin_marker), text.count(end_marker)
    section = f"{begin_marker}\n{body.strip()}\n{end_marker}"
    if begins == ends == 0:
        return text.rstrip("\n") + "\n\n" + section + "\n"
    if begins != 1 or ends != 1:
        raise CompareError(f"the generated section's markers must appear once each; found {begins} begin and "
                           f"{ends} end marker(s)")
    start, end = text.index(begin_marker), text.index(end_marker)
    if end < start:
        raise CompareError("the generated section's end marker comes before its begin marker")
    return text[:start] + section + text[end + len(end_marker):]


def write_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)  # a reader (or a crash) never sees half a file


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A markdown table: first column left-aligned, the others right-aligned."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def commit_description() -> str:
    """``git describe --always --dirty`` of the repository, or ``unknown``."""
    try:
        out = subprocess.run(["git", "-C", str(REPO_DIR), "describe", "--always", "--dirty"], capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
