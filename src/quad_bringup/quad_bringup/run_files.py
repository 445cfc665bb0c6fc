"""The JSON files of a run directory (run.json, metrics.json, nodes/*.json, recorder.json): read
leniently, written atomically. No ROS and no other quad_bringup module, so every tool can use it."""

from __future__ import annotations

import json
import math
from pathlib import Path


def read_json(path: Path):
    """The file's contents, or None when it is missing or not (yet) valid JSON: a run still going may
    not have written it."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _json_safe(value):
    """NaN and inf are not JSON: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def write_json(path: Path, data) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_json_safe(data), indent=2) + "\n")
    tmp.replace(path)  # atomic: a reader never sees half a file
