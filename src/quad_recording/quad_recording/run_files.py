"""The run directory: its creation (a unique name, never an existing directory), and its JSON files
(run.json, metrics.json, nodes/*.json, recorder.json): read leniently, written atomically. No ROS, so
every tool can use it."""

from __future__ import annotations

import errno
import json
import math
import os
import time
from pathlib import Path

from quad_common.errors import RunDirectoryError

#: Bytes reserved in a new run directory (``.reserve``) and given back when the end-of-run files do not
#: fit: a run on a full disk still writes metrics.json and run.json (a run's metrics.json is a few kB).
RESERVE_BYTES = 1 << 20
RESERVE_FILE = ".reserve"
#: An in-process run's signal log (quad_common.metrics.SIGNALS, one array each): it has no bag.
SIGNALS_FILE = "signals.npz"


def in_process_run(path) -> Path | None:
    """The run directory of an in-process run (its metrics.json says so, or it holds a signal log and no
    bag), or None."""
    path = Path(path)
    if not path.is_dir() or (path / "bag").exists():
        return None
    metrics = read_json(path / "metrics.json") or {}
    if metrics.get("mode") == "in-process" or (path / SIGNALS_FILE).is_file():
        return path
    return None


def make_run_dir(runs_dir: Path, run_id: str | None, scenario: str | None) -> Path:
    """Create ``runs_dir/run_id`` and return it; never reuse an existing directory.

    Without ``run_id`` the name is ``YYYYmmdd-HHMMSS-<scenario>``, with ``-2``, ``-3``, ... appended until
    the creation succeeds: ``mkdir`` is the claim, so simultaneous starts each get their own directory.
    Raises RunDirectoryError naming the directory and the reason (exists, read-only, no space, ...)."""
    runs_dir = Path(runs_dir)
    if run_id is not None and (not run_id or "/" in run_id or run_id in (".", "..")):
        raise RunDirectoryError(f"--run-id {run_id!r} is not a directory name")
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunDirectoryError(f"cannot create the runs directory {runs_dir}: {err.strerror}") from None
    stem = Path(scenario).stem if scenario else "run"
    base = run_id or time.strftime("%Y%m%d-%H%M%S") + f"-{stem}"
    for n in range(1, 10_000):
        path = runs_dir / (base if n == 1 else f"{base}-{n}")
        try:
            path.mkdir()
        except FileExistsError:
            if run_id is not None:
                raise RunDirectoryError(f"run directory {path} already exists; choose another --run-id") from None
            continue
        except OSError as err:
            raise RunDirectoryError(f"cannot create run directory {path}: {err.strerror}") from None
        _reserve(path)
        return path
    raise RunDirectoryError(f"no free run directory name {base}-N in {runs_dir}")


def _reserve(run_dir: Path) -> None:
    """Set RESERVE_BYTES aside for the end-of-run files (best effort: a filesystem without fallocate,
    or one already full, simply gets no reserve)."""
    try:
        fd = os.open(run_dir / RESERVE_FILE, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except OSError:
        return
    try:
        os.posix_fallocate(fd, 0, RESERVE_BYTES)
    except OSError:
        pass
    finally:
        os.close(fd)


def release_reserve(run_dir: Path) -> bool:
    """Give the reserved bytes back (True if there was a reserve)."""
    try:
        (Path(run_dir) / RESERVE_FILE).unlink()
        return True
    except OSError:
        return False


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
    """Write ``data`` as JSON, atomically (a reader never sees half a file). On a full disk the run
    directory's reserve (``.reserve``) is given back and the write tried once more. Raises OSError."""
    path = Path(path)
    text = json.dumps(_json_safe(data), indent=2) + "\n"
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        tmp.write_text(text)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        if err.errno not in (errno.ENOSPC, errno.EDQUOT) or not release_reserve(path.parent):
            raise
        tmp.write_text(text)
    tmp.replace(path)
