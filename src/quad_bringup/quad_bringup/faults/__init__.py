"""``quad faults``: the fault-injection suite. Each fault is tried from outside, the way a hostile or unlucky
user would: on a short scenario through the whole graph (``quad run``, a process of its own, so each run
leases its own DDS domain and partition), applied once the plant is ticking, or against the command line
itself. Each is judged by what it left behind:

* the run's exit status (``metrics.json: exit_status``) against the one expected, or for a command-line
  fault the exit code and a one-line message without a traceback;
* its findings (run_status: deaths, losses, surplus, foreign writers, rejections, ...) against those
  expected: every expected one present and no other, so nothing recorded was lost or polluted unless that
  is the fault;
* the bag: valid (it opens, or after a recorder fault it recovers), and no non-finite value in it outside
  the injected messages;
* the suspect the plant named, where a node was stopped or killed, and checks of the fault's own.

    quad faults [--only NAME ...] [--runs-dir DIR] [--jobs N] [--json]
    quad faults inject RUN_DIR [--outsider] [--flood KIND --seconds S --rate HZ]   (the injector)

Faults run ``--jobs`` at a time (default: the cores and one more; each run has its own DDS domain and
partition, so they do not see each other), the real-time ones afterwards, one at a time (they need the CPU
on time). The tests run a
subset through :func:`run_suite`. docs/faults.md describes the fault model and shows the last table.

The package, by concern: ``base`` (the fault model), ``catalogue`` (the faults), ``actions`` (what a fault
does to a running graph), ``checks`` (a fault's own checks), ``command_line`` (faults of the command line),
``injector`` (``quad faults inject`` / ``burst``), ``harness`` (running and judging), ``command`` (the CLI).
"""

from quad_bringup.faults.base import ENDS_EARLY_DURATION_S, INJECTED_FRAME, Fault, FaultResult, FaultRun
from quad_bringup.faults.catalogue import BY_NAME, FAULTS, OUTER_KILL_REALTIME_DEADLINE_S
from quad_bringup.faults.command import add_commands, cmd_faults, main
from quad_bringup.faults.harness import format_table, judge, run_fault, run_suite
from quad_bringup.faults.injector import burst, expected_rejections, inject

__all__ = ["BY_NAME", "ENDS_EARLY_DURATION_S", "FAULTS", "INJECTED_FRAME", "OUTER_KILL_REALTIME_DEADLINE_S",
           "Fault", "FaultResult", "FaultRun", "add_commands", "burst", "cmd_faults", "expected_rejections",
           "format_table", "inject", "judge", "main", "run_fault", "run_suite"]
