"""What a node process loads at start-up (quad_common.node_runner): ROS's message code generator stays out,
and the message type support a node needs still loads."""

from __future__ import annotations

import json
import subprocess
import sys

_PROBE = """
import json, sys
import quad_common.node_runner
from rcl_interfaces.msg import ParameterEvent
from nav_msgs.msg import Odometry
from rclpy.type_support import check_for_type_support
for msg_type in (ParameterEvent, Odometry):
    check_for_type_support(msg_type)
print(json.dumps({"generator": [m for m in ("rosidl_parser.parser", "lark") if m in sys.modules],
                  "type_support": Odometry._TYPE_SUPPORT is not None}))
"""


def test_a_node_process_loads_type_support_without_the_code_generator():
    done = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert loaded == {"generator": [], "type_support": True}
