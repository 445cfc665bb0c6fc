"""The exit-status rule (quad_bringup.run_status): one table of statuses, one of findings."""

from __future__ import annotations

import pytest

from quad_bringup import run_status
from quad_bringup.run_status import EXIT_OK, EXIT_RUN_FAILED, judge


def test_only_a_completed_run_without_findings_exits_0():
    assert judge({"exit_status": "completed"}).exit_code == EXIT_OK
    assert judge({"exit_status": "completed", "messages_lost": 0, "deaths": [], "rejected_inputs": {}}).ok


@pytest.mark.parametrize("result, key", [
    # Issue 15, item 1: the exit code ignored deaths.
    ({"deaths": [{"process": "altitude_controller", "how": "killed by SIGKILL"}]}, "deaths"),
    ({"messages_lost": 3}, "messages_lost"),
    # Issue 15, item 4: a surplus (foreign messages in the bag) was clamped to no loss.
    ({"messages_surplus": {"/quad/cmd/wrench": 31774}}, "messages_surplus"),
    ({"foreign_publishers": [{"topic": "/quad/cmd/wrench", "node": "_NODE_NAME_UNKNOWN_"}]}, "foreign_publishers"),
    ({"rejected_inputs": {"plant": {"/quad/cmd/wrench": 2}}}, "rejected_inputs"),
    ({"law_failures": {"attitude_controller": 1}}, "law_failures"),
    ({"undecodable_messages": {"/quad/cmd/wrench": 1}}, "undecodable_messages"),
    ({"metrics_error": "IncompleteBag: ..."}, "metrics_error"),
])
def test_every_finding_fails_a_completed_run_and_is_named(result, key):
    verdict = judge({"exit_status": "completed", **result})
    assert verdict.exit_code == EXIT_RUN_FAILED and verdict.findings == (key,) and len(verdict.reasons) == 1


def test_notes_are_said_but_do_not_fail():
    verdict = judge({"exit_status": "completed", "dropped_inputs": {"plant": {"/quad/cmd/wrench": 4}},
                     "stalls": {"plant": {"count": 1, "total_s": 2.5, "max_s": 2.5}}})
    assert verdict.ok and verdict.findings == () and len(verdict.notes) == 2
    assert "plant (2.5 s)" in verdict.notes[1]


@pytest.mark.parametrize("status", ["tilt_limit", "node_lost", "input_rejected", "node_exited:reference",
                                    "plant_exit_1", "container_exit_-9", "interrupted", "run_dir_lost", "bogus"])
def test_every_other_status_fails(status):
    verdict = judge({"exit_status": status, "detail": "why"})
    assert verdict.exit_code == EXIT_RUN_FAILED and verdict.reasons[0] == f"status {status}: why"


def test_the_tracking_verdict_replaces_completed():
    """The metrics' tracking verdict (quad_common.metrics.tracking_verdict) ends a completed run
    tracking_lost, exit 3; a run that ended otherwise keeps its status."""
    lost = {"axis": "z", "time_s": 4.2, "error": 0.4, "bound": 0.25}
    assert judge({"exit_status": "completed", "tracking_verdict": None}).ok
    verdict = judge({"exit_status": "completed", "tracking_verdict": lost})
    assert verdict.status == "tracking_lost" and verdict.exit_code == EXIT_RUN_FAILED
    assert verdict.reasons[0].startswith("status tracking_lost: completed, but an axis's error")
    assert judge({"exit_status": "tilt_limit", "tracking_verdict": lost}).status == "tilt_limit"
    # graph_run and the in-process run name the axis in detail, and judge says it
    named = judge({"exit_status": "tracking_lost", "detail": "z error 0.4 m", "tracking_verdict": lost})
    assert named.reasons[0] == "status tracking_lost: z error 0.4 m"


def test_infeasible_commands_are_a_note_not_a_failure():
    verdict = judge({"exit_status": "completed", "infeasible_commands": 11})
    assert verdict.ok and verdict.notes == ("11 commands replaced or raised by the allocation",)


def test_the_tables_render_for_the_docs():
    text = run_status.markdown_tables()
    assert "| `node_exited:<name>` | 3 |" in text and "| `dropped_inputs` |" in text
    assert all(line.count("|") in (4, 3) for line in text.splitlines() if line.startswith("|"))
