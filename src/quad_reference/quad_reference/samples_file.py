"""Reading a trajectory file: CSV rows ``t, x, y, z, psi`` (``trajectory.type: csv``).

The format: one sample per line, five comma-separated numbers (time [s], x, y, z [m], psi [rad]; world
ENU, as the reference message). An optional first line ``t,x,y,z,psi`` (the header, spaces allowed), blank
lines and lines starting with ``#`` are skipped. Times must be strictly increasing; at least two rows.
psi is interpolated as given (not wrapped): give a continuous sequence.

Every problem raises :class:`SamplesFileError` naming the file and the line, so a bad file stops a run
before anything starts and says where to look.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quad_reference.polynomial import strictly_increasing_error

COLUMNS = ("t", "x", "y", "z", "psi")
MAX_BYTES = 64 * 1024 * 1024  # a trajectory, not a data set: refuse to read beyond this


class SamplesFileError(ValueError):
    pass


def read_samples(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The times (n,) and points (n, 4: x, y, z, psi) of a trajectory CSV."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise SamplesFileError(f"{path}: larger than {MAX_BYTES // (1024 * 1024)} MiB")
        text = path.read_text()
    except OSError as err:
        raise SamplesFileError(f"{path}: cannot be read: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise SamplesFileError(f"{path}: is not text (UTF-8): {err.reason} at byte {err.start}") from None
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = [f.strip() for f in stripped.split(",")]
        if not rows and not lines and tuple(f.lower() for f in fields) == COLUMNS:
            continue  # the header
        if len(fields) != len(COLUMNS):
            raise SamplesFileError(f"{path} line {number}: expected {len(COLUMNS)} comma-separated numbers "
                                   f"({', '.join(COLUMNS)}), got {len(fields)}: {stripped[:80]!r}")
        try:
            values = [float(f) for f in fields]
        except ValueError:
            raise SamplesFileError(f"{path} line {number}: not a number in {stripped[:80]!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise SamplesFileError(f"{path} line {number}: values must be finite, got {stripped[:80]!r}")
        rows.append(values)
        lines.append(number)
    times = [r[0] for r in rows]
    problem = strictly_increasing_error(times)
    if problem is not None:
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise SamplesFileError(f"{path} line {lines[i]}: time {times[i]!r} s does not come after the "
                                       f"previous row's {times[i - 1]!r} s (times must be strictly increasing)")
        raise SamplesFileError(f"{path}: {problem} (rows of {', '.join(COLUMNS)})")
    data = np.array(rows, dtype=float)
    return data[:, 0], data[:, 1:]
