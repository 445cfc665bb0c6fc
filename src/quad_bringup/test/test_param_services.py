"""The parameter services' helper node (quad_common.param_services) in a process started as the graph
starts its nodes: with a parameter file whose ``/**`` sets use_sim_time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from quad_bringup.dds import allocate_domain_id, graph_environment

PROBE = textwrap.dedent("""
    import json, sys
    import rclpy
    from quad_common.param_services import ParameterServer
    rclpy.init(args=["--ros-args", "--params-file", sys.argv[1]])
    node = rclpy.create_node("attitude_controller")
    server = ParameterServer()
    server.serve(node)
    helper = server._helper
    print(json.dumps({"node_sim_time": node.get_parameter("use_sim_time").value,
                      "helper_sim_time": helper.get_parameter("use_sim_time").value,
                      "helper_subscriptions": [s.topic_name for s in helper.subscriptions],
                      "helper_services": sorted(s.srv_name for s in helper.services)}), flush=True)
    server.stop()
    node.destroy_node()
    rclpy.shutdown()
""")


@pytest.mark.graph
def test_the_helper_takes_no_process_arguments_and_reads_no_topic(tmp_path):
    """The graph's parameter file sets ``/**: use_sim_time: true``; a helper that took it subscribed to
    /clock and ran its executor once per tick in every process (5-6 % of a core each, measured)."""
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters: {use_sim_time: true}\n")
    with allocate_domain_id() as lease:
        env = dict(os.environ, **graph_environment(lease.domain_id))
        out = subprocess.run([sys.executable, "-c", PROBE, str(params)], env=env, capture_output=True, text=True,
                             timeout=60)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.splitlines()[-1])
    assert seen["node_sim_time"] is True  # the graph node does take the file
    assert seen["helper_sim_time"] is False and seen["helper_subscriptions"] == []
    # The graph node's services, under its name (srv_name is the name as created, relative).
    assert {f"attitude_controller/{name}" for name in ("get_parameters", "set_parameters", "list_parameters")} \
        <= set(seen["helper_services"])
