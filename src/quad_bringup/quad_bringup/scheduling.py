"""How the processes of a run get the CPU, and what quad run does when they do not.

* ``graph.priority`` (``quad run --priority N``): :func:`check_priority` before anything starts, then
  :func:`enter_real_time` once the plant ticks. The processes start at SCHED_OTHER and only then move to
  SCHED_FIFO N, every thread of each but Fast DDS's asynchronous sender: a process's start-up (its imports,
  about 0.6 s of CPU without a pause) at real-time priority froze a real-time graph already flying on the
  same machine, every one of its processes at once, for 0.2-0.5 s (measured, docs/faults.md), and under
  ``chrt -f`` every thread of a process inherited the priority from its first instruction.
* :class:`HangWatch`: quad run's backstop for processes that cannot run at all (status ``graph_hung``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import time
from collections.abc import Iterable
from pathlib import Path

from quad_common.errors import LaunchError

#: Threads left at SCHED_OTHER by enter_real_time: Fast DDS's asynchronous sender (resends, late joiners),
#: which the profile puts there too (config/fastdds_localhost.xml says why: it spun at SCHED_FIFO).
KEPT_ORDINARY = ("dds.asyn",)


def check_priority(priority: int) -> None:
    """``chrt -f PRIORITY`` must work here (util-linux, and root or CAP_SYS_NICE), else nothing starts."""
    chrt = shutil.which("chrt")
    if chrt is None:
        raise LaunchError("graph.priority needs chrt (util-linux), which is not installed")
    tried = subprocess.run([chrt, "-f", str(priority), "true"], capture_output=True, text=True, timeout=10)
    if tried.returncode != 0:
        raise LaunchError(f"graph.priority {priority}: chrt -f {priority} failed ({tried.stderr.strip()}); it needs "
                          "root or CAP_SYS_NICE")


@contextlib.contextmanager
def supervising_in_real_time(priority: int):
    """The launcher's own thread at SCHED_FIFO ``priority`` while it supervises a run (0: unchanged), with
    SCHED_RESET_ON_FORK: the processes it starts begin at SCHED_OTHER all the same, and its look at the
    plant (the move to real time once it ticks, the backstop) is not held up behind their start-ups and
    whatever else runs (an ordinary launcher waited up to hundreds of ms for the CPU on a busy machine, and
    the graph flew its first ticks at SCHED_OTHER meanwhile). Back to its own policy afterwards."""
    if not priority:
        yield
        return
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
    try:
        yield
    finally:
        os.sched_setscheduler(0, *before)


def enter_real_time(pids: Iterable[int], priority: int) -> int:
    """Move every thread of the processes ``pids`` to SCHED_FIFO ``priority``, but the KEPT_ORDINARY ones;
    threads they start later inherit it. A process or thread that is gone meanwhile is skipped (the
    supervisor sees to the process). Returns how many threads moved."""
    param, moved = os.sched_param(priority), 0
    for pid in pids:
        try:
            tids = os.listdir(f"/proc/{pid}/task")
        except OSError:
            continue
        for tid in tids:
            stat = thread_stat(pid, tid)
            if stat is None or stat[0].startswith(KEPT_ORDINARY):  # gone, or left ordinary
                continue
            try:
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
                moved += 1
            except ProcessLookupError:
                continue
    return moved


#: How much longer than the nodes' own deadlines quad run's backstop (HangWatch) waits before it ends a run.
HANG_GRACE_S = 10.0


class HangWatch:
    """quad run's own backstop for a graph whose processes cannot run at all, which the nodes' deadlines
    (they need their processes to run) never catch: a real-time livelock (two Fast DDS threads spinning at
    SCHED_FIFO starved every other thread of the machine for 22 min, docs/faults.md), a hang in native code,
    every process stopped. :meth:`check` answers why the run must end (status ``graph_hung``): the plant did
    not start ticking within ``start_limit_s``, or, once it ticked, its process's main thread (where the
    plant's executor runs, in a container too) got no CPU time for ``silence_limit_s``. A plant that waits
    for commands still runs its watchdog, and its own deadlines end that run first."""

    def __init__(self, plant_pid: int | None, start_limit_s: float, silence_limit_s: float):
        self.plant_pid, self.start_limit_s, self.silence_limit_s = plant_pid, start_limit_s, silence_limit_s
        self._started_at = time.monotonic()
        self._cpu, self._cpu_since = None, self._started_at

    def check(self, now: float, ticking: bool) -> str | None:
        if not ticking:
            if now - self._started_at > self.start_limit_s:
                return (f"the plant did not start ticking within {self.start_limit_s:g} s of wall time and the "
                        "nodes' own start-up timeout did not end the run: its processes could not run")
            return None
        cpu = main_thread_cpu_ticks(self.plant_pid) if self.plant_pid else None
        if cpu is None or cpu != self._cpu:  # gone (the other checks see to that), or it ran
            self._cpu, self._cpu_since = cpu, now
            return None
        if now - self._cpu_since > self.silence_limit_s:
            return (f"the plant's process got no CPU time for {now - self._cpu_since:.0f} s of wall time and no "
                    "node ended the run: its processes could not run (stopped, hung or starved)")
        return None


def thread_stat(pid: int, tid: int | str) -> tuple[str, list[str]] | None:
    """(name, fields) of a thread's /proc/<pid>/task/<tid>/stat, ``fields[0]`` being proc(5)'s field 3 (the
    state; field n is ``fields[n - 3]``); None when it is gone. The name may hold spaces and parentheses."""
    try:
        stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
    except OSError:
        return None
    return stat[stat.index("(") + 1:stat.rindex(")")], stat[stat.rindex(")") + 2:].split()


def main_thread_cpu_ticks(pid: int) -> int | None:
    """User plus system CPU time of a process's main thread in clock ticks (proc(5) stat fields 14-15);
    None when it is gone."""
    stat = thread_stat(pid, pid)
    return None if stat is None else int(stat[1][11]) + int(stat[1][12])
