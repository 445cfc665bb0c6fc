"""Errors a user can act on: each command prints one as one line (``quad: error: ...``) and exits 2.

They live here, in a module that is never run as ``__main__``, so that every module raising or catching
them sees the same classes (``python -m quad_cli.cli`` once made ``cli`` a second module, whose
error class ``graph_run`` raised and ``cli.main`` never caught: a traceback instead of a message)."""

from __future__ import annotations


class QuadError(Exception):
    """Bad input, or an environment the command cannot run in; the message says what and how to fix it."""


class RunDirectoryError(QuadError):
    """The run directory cannot be created, or exists already."""


class LaunchError(QuadError):
    """The graph cannot be started here: no free DDS domain, an unusable RMW, shared memory, a file that
    cannot be written."""
