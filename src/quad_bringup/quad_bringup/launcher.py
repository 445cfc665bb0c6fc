"""Start and stop the OS processes of one run, and never leave one behind.

:class:`ProcessGroup` is the small process supervisor the bring-up uses instead of ``ros2 launch``:

* every child is started in its **own session** (hence its own process group), so one ``killpg``
  reaches the child and everything it forked, and a Ctrl-C in the terminal does not hit the children
  directly (the supervisor decides the order and the grace period);
* stdout and stderr go to ``<log_dir>/<name>.log``; :meth:`ProcessGroup.tail` returns its last lines
  for error reports;
* :meth:`ProcessGroup.stop` escalates SIGINT -> SIGTERM -> SIGKILL per process group, waits until
  no live process of the group is left (grandchildren included), and always reaps the child; it is
  idempotent, and safe from an ``atexit`` hook or a signal handler (it takes no lock and only polls);
* the context manager stops everything on exit, whatever the exit (exception, KeyboardInterrupt, or
  SIGTERM to the supervisor, which it turns into SystemExit while inside the ``with`` block);
* each child gets ``PR_SET_PDEATHSIG`` (SIGTERM by default): if the supervisor itself is SIGKILLed,
  the kernel still tells each child to shut down cleanly.

Limits: a grandchild that calls ``setsid()`` itself leaves the group and is out of reach (none of the
graph's processes do). Grandchildren orphaned by an exiting child are reparented to PID 1 (or a
subreaper), which reaps them; the supervisor only waits until they are dead. ``PR_SET_PDEATHSIG``
fires when the *thread* that started the child exits, so start children from a thread that lives as
long as the run (normally the main thread).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import signal
import subprocess
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

_PR_SET_PDEATHSIG = 1


def _libc_prctl():
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl
    except (OSError, AttributeError):  # not Linux
        return None


_PRCTL = _libc_prctl()  # resolved before any fork: the child must not load libraries


@dataclass
class _Child:
    name: str
    popen: subprocess.Popen
    log_path: Path
    argv: list[str]
    started: float = field(default_factory=time.monotonic)
    # Set once the leader is reaped and its group was seen empty. From then on the group's number may
    # be reused by an unrelated process group, so it must never be signalled again.
    group_done: bool = False

    @property
    def pgid(self) -> int:
        return self.popen.pid  # the child is its session's leader, so pgid == pid


def _live_groups(pgids: set[int]) -> set[int]:
    """Which of ``pgids`` still have a live (non-zombie) process.

    Zombies do not count: ours are reaped by Popen.poll(), and orphaned ones are PID 1's to reap (they
    are dead already, but ``killpg(pgid, 0)`` keeps reporting them until PID 1 gets round to it).
    """
    candidates = set()
    for pgid in pgids:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            continue
        except PermissionError:
            pass
        candidates.add(pgid)
    if not candidates:
        return set()
    try:
        entries = os.listdir("/proc")
    except OSError:
        return candidates  # no procfs: trust killpg
    live = set()
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read()
        except OSError:
            continue  # exited meanwhile
        # The fields after the parenthesised command name: state ppid pgrp ...
        rest = stat[stat.rfind(b")") + 2:].split()
        if len(rest) >= 3 and rest[0] != b"Z":
            pgrp = int(rest[2])
            if pgrp in candidates:
                live.add(pgrp)
    return live


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


class ProcessGroup:
    """The OS processes of one run, by name.

    Args:
        log_dir: default directory for ``<name>.log`` files (``start`` may override it per child).
        parent_death_signal: signal each child receives if this process dies without stopping it
            (None disables).
        handle_sigterm: inside ``with``, turn a SIGTERM to this process into ``SystemExit`` so the
            ``with`` block unwinds and stops the children (only from the main thread, and only if
            SIGTERM still has its default action).
        stop_grace_s: the SIGINT grace period of the stop at the end of the ``with`` block and at exit.
    """

    def __init__(self, log_dir: str | Path | None = None, *,
                 parent_death_signal: int | None = signal.SIGTERM, handle_sigterm: bool = True,
                 stop_grace_s: float = 5.0):
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.parent_death_signal = parent_death_signal
        self.handle_sigterm = handle_sigterm
        self.stop_grace_s = stop_grace_s
        self._children: dict[str, _Child] = {}
        self._exited: list[tuple[str, int]] = []
        self._exited_names: set[str] = set()
        self._atexit_registered = False
        self._old_sigterm = None

    # -- starting ----------------------------------------------------------------------------------

    def start(self, name: str, argv: list[str], env: dict[str, str | None] | None = None,
              log_dir: str | Path | None = None, *, cwd: str | Path | None = None) -> subprocess.Popen:
        """Start ``argv`` as ``name`` in a new session; output to ``<log_dir>/<name>.log``.

        ``env`` is overlaid on this process's environment; a value of None removes the variable.
        """
        if name in self._children:
            raise ValueError(f"a process named {name!r} was already started in this group")
        log_dir = Path(log_dir) if log_dir is not None else self.log_dir
        if log_dir is None:
            raise ValueError("no log_dir given (neither to start() nor to ProcessGroup())")
        log_dir.mkdir(parents=True, exist_ok=True)
        log_path = log_dir / f"{name}.log"

        full_env = dict(os.environ)
        for key, value in (env or {}).items():
            if value is None:
                full_env.pop(key, None)
            else:
                full_env[key] = str(value)

        parent_pid = os.getpid()
        death_sig = self.parent_death_signal

        def in_child() -> None:  # runs between fork and exec: no imports, no allocation-heavy work
            if death_sig is not None and _PRCTL is not None:
                _PRCTL(_PR_SET_PDEATHSIG, int(death_sig), 0, 0, 0)
                if os.getppid() != parent_pid:  # the parent died before prctl took effect
                    os._exit(1)

        with open(log_path, "wb") as log:
            popen = subprocess.Popen(
                [str(a) for a in argv], stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                env=full_env, cwd=cwd, start_new_session=True,
                preexec_fn=in_child if death_sig is not None and _PRCTL is not None else None,
                close_fds=True)
        # The child holds its own descriptor of the log; ours is closed by the with block.
        self._children[name] = _Child(name, popen, log_path, [str(a) for a in argv])
        if not self._atexit_registered:
            atexit.register(self.stop)
            self._atexit_registered = True
        return popen

    # -- watching ----------------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        return list(self._children)

    def pid(self, name: str) -> int:
        return self._children[name].popen.pid

    def log_path(self, name: str) -> Path:
        return self._children[name].log_path

    def running(self) -> list[str]:
        """Names whose process has not exited yet."""
        self.poll()
        return [n for n, c in self._children.items() if c.popen.returncode is None]

    def poll(self) -> list[tuple[str, int]]:
        """``(name, returncode)`` of every child that has exited so far, in the order they were seen.

        A negative code is the signal that killed it (``-9``: SIGKILL).
        """
        for name, child in self._children.items():
            if name not in self._exited_names and self._reap(child) is not None:
                # Check-then-add without a lock: a nested call from a signal handler may get here
                # first, hence the membership test rather than relying on the poll() transition.
                self._exited_names.add(name)
                self._exited.append((name, child.popen.returncode))
        return list(self._exited)

    def returncode(self, name: str) -> int | None:
        self.poll()
        return self._children[name].popen.returncode

    def wait(self, name: str, timeout: float | None = None) -> int:
        """Wait for one child to exit; its return code. Raises TimeoutError."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            code = self.returncode(name)
            if code is not None:
                return code
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"{name} still running after {timeout} s")
            time.sleep(0.02)

    def wait_all(self, timeout: float | None = None) -> dict[str, int]:
        """Wait until every child has exited; ``{name: returncode}``. Raises TimeoutError naming the rest."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = self.running()
            if not left:
                return {n: c.popen.returncode for n, c in self._children.items()}
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"still running after {timeout} s: {', '.join(left)}")
            time.sleep(0.02)

    def tail(self, name: str, n: int = 20) -> str:
        """The last ``n`` lines of ``name``'s log (for error messages)."""
        path = self._children[name].log_path if name in self._children else None
        if path is None or not path.exists():
            return ""
        with open(path, "rb") as f:
            # Read backwards in blocks until enough newlines are seen: logs can be long.
            f.seek(0, os.SEEK_END)
            end = f.tell()
            block, data = 8192, b""
            while end > 0 and data.count(b"\n") <= n:
                step = min(block, end)
                end -= step
                f.seek(end)
                data = f.read(step) + data
        lines = deque(data.decode("utf-8", "replace").splitlines(), maxlen=n)
        return "\n".join(lines)

    def describe_failures(self, n: int = 20) -> str:
        """A report of every child that exited with a non-zero code, with the tail of its log."""
        parts = []
        for name, code in self.poll():
            if code != 0:
                parts.append(f"--- {name} exited with {code}; last lines of {self.log_path(name)}:\n"
                             f"{self.tail(name, n)}")
        return "\n".join(parts)

    # -- stopping ----------------------------------------------------------------------------------

    def stop(self, grace_s: float | None = None, names: list[str] | None = None, *,
             term_s: float | None = None, kill_s: float = 5.0) -> dict[str, int | None]:
        """Stop children and everything in their process groups; ``{name: returncode}``.

        Each group gets SIGINT (what rclpy and the recorder treat as "shut down cleanly") and
        ``grace_s`` (default: ``stop_grace_s``) to finish, then SIGTERM and ``term_s`` (default
        ``min(grace_s, 2)``), then SIGKILL.
        A group is done when its leader is reaped and no live process is left in it, so a
        grandchild that ignores SIGINT is escalated too. ``names`` restricts the stop to some children
        (e.g. stop the plant first, then the recorder so it can drain).

        Safe to call repeatedly, from ``atexit`` and from a signal handler: everything it does is
        idempotent and it only polls (``Popen.poll`` never blocks on another caller).
        """
        grace_s = self.stop_grace_s if grace_s is None else grace_s
        selected = [c for n, c in self._children.items() if names is None or n in names]
        term_s = min(grace_s, 2.0) if term_s is None else term_s
        pending = self._unfinished(selected)
        for sig, budget in ((signal.SIGINT, grace_s), (signal.SIGTERM, term_s), (signal.SIGKILL, kill_s)):
            if not pending:
                break
            for child in pending:
                _signal_group(child.pgid, sig)
                # A stopped child acts on a signal only once it runs (systemd sends SIGCONT too). Only with SIGTERM,
                # once the grace for SIGINT is over: the others have stopped by then, so a stopped node's
                # resumption (the rest of its interrupted tick) no longer makes them publish after the recorder.
                if sig == signal.SIGTERM:
                    _signal_group(child.pgid, signal.SIGCONT)
            deadline = time.monotonic() + budget
            while True:
                pending = self._unfinished(pending)
                if not pending or time.monotonic() >= deadline:
                    break
                time.sleep(0.01)
        self.poll()
        if names is None and self._atexit_registered and not pending:
            atexit.unregister(self.stop)
            self._atexit_registered = False
        return {c.name: c.popen.returncode for c in selected}

    @staticmethod
    def _reap(child: _Child) -> int | None:
        """Reap the leader if it exited (non-blocking); its return code, or None if it runs."""
        if child.popen.returncode is None and child.popen.poll() is not None:
            # Check the group right at the reaping: while any member lives, the group number stays
            # reserved; once we see it empty we stop using it (see _Child.group_done).
            child.group_done = child.pgid not in _live_groups({child.pgid})
        return child.popen.returncode

    @classmethod
    def _unfinished(cls, children: list[_Child]) -> list[_Child]:
        """Those whose leader is not reaped yet or whose group still has a live process."""
        for child in children:
            cls._reap(child)
        # A group whose leader runs is live: only those with a reaped leader need the scan of /proc (one
        # scan reads every process's stat; at 100 polls a second it cost the launcher 0.4 s of CPU a stop).
        live = _live_groups({c.pgid for c in children if not c.group_done and c.popen.returncode is not None})
        pending = []
        for child in children:
            if child.group_done:
                continue
            if child.popen.returncode is not None and child.pgid not in live:
                child.group_done = True
                continue
            pending.append(child)
        return pending

    # -- context manager ---------------------------------------------------------------------------

    def __enter__(self) -> ProcessGroup:
        if (self.handle_sigterm and threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL):
            self._old_sigterm = signal.signal(signal.SIGTERM, _sigterm_to_exit)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._old_sigterm is not None:
            # Already stopping: a further SIGTERM must not abort the stop half-way.
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            self.stop()
        except KeyboardInterrupt:
            # A second Ctrl-C while stopping: the user is impatient, not asking to leave children behind.
            self.stop(grace_s=0.0, term_s=0.5)
            raise
        finally:
            if self._old_sigterm is not None:
                signal.signal(signal.SIGTERM, self._old_sigterm)
                self._old_sigterm = None


def _sigterm_to_exit(signum, frame) -> None:
    # Unwind the main thread like Ctrl-C does, so `with ProcessGroup()` stops the children.
    raise SystemExit(128 + signum)
