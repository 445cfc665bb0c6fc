"""The faults of ``quad faults``, each with what it must end as (docs/faults.md lists them)."""

from __future__ import annotations

import signal

from quad_bringup.faults.actions import (
    cap_recorder_file_size,
    delete_run_dir,
    freeze_all_but,
    gain_overflow,
    injector,
    kill,
    param_burst,
    pause,
    quiesce_then_kill_recorder,
    replace_commands_with_nan,
    replay_into_run,
    signal_launcher,
    starve_while_dead,
)
from quad_bringup.faults.base import FAST, Fault
from quad_bringup.faults.checks import (
    all_of,
    bag_counts_match,
    death,
    detail_names,
    failsafe_ran_both_phases,
    metrics_despite_the_gap,
    nothing_reached_the_graph,
    recovered_loss,
    rejected_as_expected,
    shared_memory_off,
    stalled,
    took,
    tracking_within,
)
from quad_bringup.faults.command_line import (
    cli_concurrent_default_ids,
    cli_existing_run_dir,
    cli_inject_into_finished_run,
    cli_leases_exhausted,
    cli_read_only_runs_dir,
    cli_same_run_id,
    cli_unusable_lock_entries,
    cli_wrong_rmw,
)

#: A node lost during the start's transient leaves the failsafe's zero torques a vehicle still turning: a
#: kill at t = 1.0 s ended in tilt_limit during the hover (250/50 Hz), as one at 0.5 s did with hover_s = 1.
#: In real time at 250/50 Hz the pitch swings at up to 6 rad/s until about t = 2.2 s (measured, with and
#: without this branch's changes alike), so the real-time kills come later still.
AFTER_TRANSIENT_S = 1.5
AFTER_TRANSIENT_REALTIME_S = 2.5


#: The plant's real-time command deadline for a killed node other than the attitude node: that fault is
#: about the attitude node's stale input (graph.realtime_input_deadline_s), not about the attitude node's
#: own punctuality, which kill_attitude_controller_realtime checks at the default 50 ms. With 50 ms here a
#: single late command of the (healthy) attitude node ended the run first, naming it, in 1 of 2 full
#: suites on a quiet 2-core machine (load 2.5-4.6): every tick of that run was 0.19 s behind schedule; with
#: 0.15 s it still did so once on CI (stop 18, before the kill at 2.5 s). The kill is caught on the stale
#: input whatever this deadline (the attitude node goes on publishing), so it is long: 0.5 s.
OUTER_KILL_REALTIME_DEADLINE_S = 0.5


def _killed(process: str, realtime: bool = False, item: str = "") -> Fault:
    mode = " of a real-time run" if realtime else ""
    settings = FAST
    if realtime and process != "attitude_controller":
        settings = FAST + (f"plant.failsafe.realtime_deadline_s={OUTER_KILL_REALTIME_DEADLINE_S}",)
    return Fault(f"kill_{process}{'_realtime' if realtime else ''}", f"SIGKILL the {process.replace('_', ' ')}{mode}",
                 "node_lost", item, findings=frozenset({"deaths"}), suspect=process, action=kill(process),
                 realtime=realtime, duration_s=5.0 if realtime else None, settings=settings,
                 at_s=AFTER_TRANSIENT_REALTIME_S if realtime else AFTER_TRANSIENT_S,
                 check=all_of(death(process), failsafe_ran_both_phases))


def _stopped(process: str, seconds: float) -> Fault:
    return Fault(f"stop_{process}", f"SIGSTOP the {process.replace('_', ' ')} for {seconds:g} s (a hang), then "
                 "SIGCONT", "node_lost", "2", suspect=process, action=pause(process, seconds),
                 at_s=AFTER_TRANSIENT_S, check=failsafe_ran_both_phases)


#: A fault through a tool (an injector, quad param), connected while the plant waits (plant_paused): the
#: other nodes' input deadline and the plant's failsafe deadline are long enough for that wait.
TOOL = {"duration_s": 4.0, "at_s": 0.5, "settings": FAST + ("plant.failsafe.deadline_s=20",
                                                              "/**.graph.input_timeout_s=60")}
#: An outsider's flood: 2 s more than TOOL. The flood starts only once the injector (a process of its own)
#: is up, 1-2.5 s of wall time after the action on a loaded machine; in a 4 s run at 0.5x real time it
#: overlapped the graph's last 1.3 s, too short for a node to see the foreign writer and judge it (measured).
OUTSIDER = {**TOOL, "duration_s": 6.0}
#: What an insider's bad messages leave: rejections, the injected messages beyond what the graph published,
#: the injector as a writer the topic table does not name, and its undecodable bytes in the bag.
INSIDER = frozenset({"rejected_inputs", "messages_surplus", "foreign_publishers", "undecodable_messages"})

FAULTS: tuple[Fault, ...] = (
    # An insider (the run's own partition, as a faulty node would be): every kind of bad message.
    Fault("bad_messages", "NaN, inf, absurd values, broken structure and undecodable bytes on every node input, "
          "from a writer inside the run's partition", "completed", "5", findings=INSIDER,
          action=injector(), injected=True,
          check=all_of(rejected_as_expected(), tracking_within(0.2)), **TOOL),
    Fault("rejected_command_stream", "an insider answers every state with a NaN command and the attitude "
          "controller hangs: nothing but rejected commands", "input_rejected", "3", suspect="attitude_controller",
          findings=INSIDER - {"undecodable_messages"},
          action=replace_commands_with_nan, injected=True, check=failsafe_ran_both_phases,
          # Past the start's transient, as the kills: stopped at t = 0.5 s (TOOL's time) the failsafe's hold
          # and hover ended in tilt_limit in 2 of 5 runs, depending on where in the transient the stop fell.
          **{**TOOL, "at_s": AFTER_TRANSIENT_S, "duration_s": None}),
    # Outsiders: a program in the run's domain without its partition.
    Fault("foreign_wrench_flood", "a foreign node publishing plausible wrenches at 2 kHz into the run's domain",
          "completed", "4", findings=frozenset({"foreign_publishers"}),
          action=injector("--outsider", "--flood", "wrench", "--seconds", "4", "--rate", "2000"),
          check=all_of(nothing_reached_the_graph, tracking_within(0.2)), **OUTSIDER),
    Fault("foreign_nan_odometry", "a foreign node sending NaN odometry stamped for the coming ticks",
          "completed", "5", findings=frozenset({"foreign_publishers"}),
          action=injector("--outsider", "--flood", "odom-nan", "--seconds", "4", "--rate", "500"),
          check=nothing_reached_the_graph, **OUTSIDER),
    Fault("foreign_future_flood", "a foreign node sending plausible odometry with random future stamps at 3 kHz",
          "completed", "5", findings=frozenset({"foreign_publishers"}),
          action=injector("--outsider", "--flood", "odom-future", "--seconds", "4", "--rate", "3000"),
          check=nothing_reached_the_graph, **OUTSIDER),
    Fault("replay_into_live_run", "quad replay --domain-id of the live run's leased domain", "completed", "4",
          action=replay_into_run, **TOOL),
    # Processes killed.
    _killed("attitude_controller"),
    _killed("altitude_controller"),
    _killed("position_controller"),
    _killed("disturbance_observer"),
    _killed("reference"),
    # The dead node named although a node downstream was starved meanwhile for longer than its stall-report
    # time (1 s): it resumes 0.1 s after the plant's 2 s deadline, 0.45 s before the failsafe's end. Its
    # report used to wait for another 0.9 s of its own (its deadline moved on by its stall) and came after
    # the end, so the plant named the starved node (kill_reference at load 7 did it by chance).
    Fault("kill_reference_attitude_starved", "SIGKILL the reference, and 0.1 s later stop the attitude controller "
          "(waiting on it) for 2 s", "node_lost", findings=frozenset({"deaths"}), suspect="reference",
          action=starve_while_dead("reference", "attitude_controller", 0.1, 2.0), at_s=AFTER_TRANSIENT_S,
          check=all_of(death("reference"), failsafe_ran_both_phases)),
    _killed("attitude_controller", realtime=True),
    _killed("altitude_controller", realtime=True, item="1"),
    Fault("kill_plant", "SIGKILL the plant", "plant_lost", findings=frozenset({"deaths"}), action=kill("plant"),
          check=death("plant")),
    Fault("kill_recorder", "SIGKILL the recorder", "recorder_lost", findings=frozenset({"deaths"}),
          action=kill("recorder"), check=all_of(death("recorder"), recovered_loss(zero=False))),
    Fault("kill_recorder_quiet", "SIGKILL the recorder 1.5 s after the graph fell quiet (plant stopped)",
          "recorder_lost", findings=frozenset({"deaths"}), action=quiesce_then_kill_recorder,
          check=recovered_loss(zero=True, resumed="plant")),
    Fault("kill_container", "SIGKILL the container of a --compose run", "container_exit_-9",
          findings=frozenset({"deaths"}), compose=True, action=kill("container"), check=death("container")),
    Fault("kill_inner_container", "SIGKILL the inner-loop container (observer + attitude) of a --layout loops run",
          "node_lost", findings=frozenset({"deaths"}), layout="loops", action=kill("inner"), at_s=AFTER_TRANSIENT_S,
          check=all_of(death("inner"), took(["disturbance_observer", "attitude_controller"]),
                        failsafe_ran_both_phases)),
    Fault("kill_io_container", "SIGKILL the plant + recorder container of a --layout loops run", "plant_lost",
          findings=frozenset({"deaths"}), layout="loops", action=kill("io"), at_s=AFTER_TRANSIENT_S,
          check=all_of(death("io"), took(["plant", "recorder"]))),
    # Processes that hang, and resume.
    Fault("stop_plant", "SIGSTOP the plant for 2.5 s (lockstep), then SIGCONT", "completed", "2",
          action=pause("plant", 2.5), duration_s=6.0, check=all_of(stalled("plant", 2.0), bag_counts_match)),
    Fault("stop_plant_realtime", "SIGSTOP the plant of a real-time run for 0.08 s, then SIGCONT", "completed", "2",
          realtime=True, action=pause("plant", 0.08), check=bag_counts_match),
    _stopped("attitude_controller", 3.0),
    _stopped("altitude_controller", 3.0),
    # Every process but the recorder stopped for good: no node's deadline can fire (they need their processes
    # to run), as in the real-time livelock of docs/faults.md; quad run's backstop ends the run, and its stop
    # (SIGTERM with SIGCONT) lets the stopped nodes shut down cleanly.
    # A resumed node gets the stop's SIGINT and SIGTERM at once: one request (node_runner.StopSignals). As two,
    # the second raised KeyboardInterrupt mid-tick, between a publish and its count (3 messages more in the
    # bag than the nodes counted, 1 run of 4 in session 19). A 1 s input deadline shortens the failsafe
    # budget the backstop waits for: frozen for budget + 10 s + the stop's 5 s SIGINT grace, the graph's
    # participants outlived DDS's 20 s liveliness lease, the recorder dropped them, and the last messages
    # of their interrupted tick went nowhere (2 lost at 22.6 s frozen, measured); a loss is allowed for a
    # machine slow enough to reach the lease all the same.
    Fault("stop_graph", "SIGSTOP every process but the recorder, for good", "graph_hung", "2",
          settings=FAST + ("/**.graph.input_timeout_s=1",), may=frozenset({"messages_lost"}),
          action=freeze_all_but("recorder"), at_s=AFTER_TRANSIENT_S,
          check=detail_names("no CPU time")),
    # Whether the writers' histories (1000 messages) overflow in 5 s depends on how fast the graph ticks
    # meanwhile: a loss is counted when there is one, and the metrics leave out the ticks the bag lacks.
    Fault("stop_recorder", "SIGSTOP the recorder for 5 s, then SIGCONT", "completed", "8",
          may=frozenset({"messages_lost"}), action=pause("recorder", 5.0), duration_s=8.0,
          check=all_of(stalled("recorder", 4.0), metrics_despite_the_gap)),
    # Signals from outside.
    Fault("term_plant", "SIGTERM the plant", "plant_stopped", "8", action=kill("plant", signal.SIGTERM),
          check=detail_names("SIGTERM")),
    # A run long enough that the recorder's bounded drain (5 s while messages keep coming) ends before it.
    Fault("term_recorder", "SIGTERM the recorder (it must drain, close the bag and stop)", "recorder_stopped", "8",
          may=frozenset({"messages_lost"}), action=kill("recorder", signal.SIGTERM), duration_s=15.0),
    Fault("term_launcher", "SIGTERM to quad run (as `timeout` sends it)", "interrupted", "8",
          action=signal_launcher(signal.SIGTERM), check=all_of(detail_names("SIGTERM"), bag_counts_match)),
    Fault("hup_launcher", "SIGHUP to quad run (its terminal closed)", "interrupted", "8",
          action=signal_launcher(signal.SIGHUP), check=all_of(detail_names("SIGHUP"), bag_counts_match)),
    # Gains.
    Fault("gain_overflow", "quad param set nftsmc.exponent_q 1.0e+308 and nftsmc.rho [1e308]*3 on a live run",
          "completed", "3", action=gain_overflow, **TOOL),
    Fault("param_burst_realtime", "a burst of list, get and describe calls during a real-time run", "completed",
          "12", realtime=True, action=param_burst, duration_s=12.0, at_s=0.1),
    # Files and the environment.
    Fault("run_dir_deleted", "the run directory deleted while the graph flies", "run_dir_lost", "7",
          action=delete_run_dir, may=frozenset({"messages_lost", "metrics_error"}), bag=False),
    Fault("disk_full", "the recorder's file size capped at its current size (RLIMIT_FSIZE)", "recorder_failed", "7",
          may=frozenset({"messages_lost"}), action=cap_recorder_file_size),
    Fault("disk_full_tmpfs", "the runs directory on a 3 MiB tmpfs that fills up mid-run (a real full disk)",
          "recorder_failed", "7", may=frozenset({"messages_lost"}), namespace="disk:3m", duration_s=6.0),
    Fault("shm_full", "/dev/shm of 2 MiB: the run falls back to UDP instead of dying of SIGBUS", "completed", "9",
          namespace="shm:2m", duration_s=1.0, check=shared_memory_off),
    Fault("compose_completes", "a --compose run: the container's normal exit is no death", "completed", "10",
          compose=True, duration_s=1.0, check=bag_counts_match),
    # The command line.
    Fault("existing_run_dir", "quad run into an existing run directory (graph mode)", "exit 2", "6",
          cli=cli_existing_run_dir),
    Fault("same_run_id_twice", "two graph runs with the same --run-id at once", "exit 0+2", "6", cli=cli_same_run_id),
    Fault("concurrent_default_ids", "eight runs started at once without --run-id", "exit 0", "6",
          cli=cli_concurrent_default_ids),
    Fault("read_only_runs_dir", "a read-only runs directory", "exit 2", "7", cli=cli_read_only_runs_dir),
    Fault("leases_exhausted", "every DDS domain lease held", "exit 2", "9", cli=cli_leases_exhausted),
    Fault("unusable_lock_entries", "99 of the 100 domain lock entries are directories", "exit 0", "9",
          cli=cli_unusable_lock_entries),
    Fault("wrong_rmw", "RMW_IMPLEMENTATION=rmw_cyclonedds_cpp (not installed)", "exit 2", "9", cli=cli_wrong_rmw),
    Fault("inject_into_finished_run", "quad faults inject on a finished run", "exit 2", "12",
          cli=cli_inject_into_finished_run),
)
BY_NAME = {f.name: f for f in FAULTS}
