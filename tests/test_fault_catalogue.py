"""The fault catalogue of ``quad faults`` without running it (no DDS): every fault can be judged."""

from __future__ import annotations

import json

from quad_bringup import faults


def test_a_fault_that_must_end_the_run_leaves_it_room_to_do_so():
    # Lockstep runs reach the action up to ~2 s of simulation late on a fast machine (the harness sees the
    # plant's time in progress lines at most every 0.5 s of wall time, at RTF up to 4); the failsafe after
    # a death then flies hold + hover (0.55 s) more.
    for fault in faults.FAULTS:
        if fault.action is None or fault.expected == "completed" or fault.realtime:
            continue
        assert fault.run_duration_s >= fault.at_s + 5.0, fault.name


def test_an_action_in_the_last_half_second_of_a_full_run_is_a_problem(tmp_path):
    fault = faults.BY_NAME["kill_inner_container"]
    (tmp_path / "metrics.json").write_text(json.dumps({"exit_status": "completed",
                                                       "end_time_s": fault.run_duration_s}))
    late = faults.FaultResult(fault)
    context = faults.FaultRun(fault, tmp_path, {}, None, late.notes, {"action_at_s": fault.run_duration_s - 0.2})
    faults.judge(late, tmp_path, context)
    assert any("too late to judge" in p for p in late.problems), late.problems

    in_time = faults.FaultResult(fault)
    context = faults.FaultRun(fault, tmp_path, {}, None, in_time.notes, {"action_at_s": 1.5})
    faults.judge(in_time, tmp_path, context)
    assert not any("too late" in p for p in in_time.problems), in_time.problems
