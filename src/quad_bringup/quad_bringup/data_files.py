"""Where quad_bringup's data files are (``config``: parameter files and DDS profiles, ``scenarios``,
``tuned``, ``distributions``): one lookup for all of them, light enough for quad_bringup.dds to import.

In order: the source tree's, beside the package (``make venv`` installs the packages editable); where
setup.py's data_files put them under the running Python's prefix (a pip-installed wheel:
``<prefix>/share/quad_bringup``); the ament index's share directory (a colcon workspace, found through
AMENT_PREFIX_PATH). Installed, the scenarios sit beside the parameter files in ``config``.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGE = "quad_bringup"


def data_dir_candidates(name: str) -> Iterator[Path]:
    """Where data directory ``name`` may be, in the order they are tried; lazily, so that a lookup that the
    source tree answers (the usual case) never asks the ament index."""
    installed = "config" if name == "scenarios" else name
    yield PACKAGE_DIR.parent / name
    yield Path(sys.prefix) / "share" / PACKAGE / installed
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory(PACKAGE))
    except Exception:  # noqa: BLE001 - not installed through colcon, AMENT_PREFIX_PATH unset, no ament_index
        return
    yield share / installed


def package_data_dir(name: str) -> Path:
    """The first candidate directory that exists; without one, the source path, so that the error that
    follows names where the files were expected."""
    candidates = data_dir_candidates(name)
    source = next(candidates)
    return source if source.is_dir() else next((c for c in candidates if c.is_dir()), source)


def package_data_file(name: str, file: str) -> Path:
    """File ``file`` of data directory ``name``, from the first candidate that has it; FileNotFoundError
    naming every place looked in otherwise."""
    tried = []
    for directory in data_dir_candidates(name):
        tried.append(directory / file)
        if tried[-1].is_file():
            return tried[-1]
    raise FileNotFoundError(f"{file} not found; looked in: " + ", ".join(map(str, tried)))
