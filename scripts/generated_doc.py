"""Writing a generated report (docs/*.md) without losing its hand-written conclusions.

Everything above ``CONCLUSIONS_MARKER`` is regenerated; the "## Conclusions" section holding the marker,
and everything after it, is kept as the author wrote it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from quad_studies.results_doc import write_atomically

CONCLUSIONS_MARKER = "<!-- conclusions: hand-written below this line; kept when the file is regenerated -->"


def write_keeping_conclusions(path: Path, body: str) -> None:
    conclusions = f"\n## Conclusions\n\n{CONCLUSIONS_MARKER}\n\n(to be written)\n"
    if path.is_file():
        old = path.read_text()
        cut = old.find(CONCLUSIONS_MARKER)
        if cut >= 0:
            heading = old.rfind("\n## Conclusions", 0, cut)
            conclusions = old[heading if heading >= 0 else cut:]
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, body + conclusions)  # a killed run leaves the old file whole
    print(f"wrote {path}", file=sys.stderr)
