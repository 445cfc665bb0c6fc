"""Parameter services that never delay a tick: a node's standard parameter services (``list``, ``get``,
``describe``, ``set``, ...) answered from a thread of their own.

rclpy creates them on the node itself, so its executor runs them between ticks: a burst of ``quad param``
calls once made a ``--realtime`` run miss the plant's 50 ms deadline (issue 15; measured before and after in
docs/faults.md). rclpy 7.1 offers ``Node(start_parameter_services=False)`` and its own ``ParameterService``
class, which creates the six services on whatever object it is given and answers them through that
object's parameter methods. Here it is given a small host that creates the services on a helper node (one
per process, spun by a SingleThreadedExecutor in a daemon thread) under the graph node's name
(``/<node>/get_parameters``, ...: clients find services by name, not by node), and forwards every
parameter call to the graph node. The tick's executor never sees them.

Thread safety: the services read the node's declared parameters (a dict rclpy only changes in
``set_parameters``, which now runs in this thread) and call its on-set callback, which hands a change to
``LawSwitcher.request`` (under the switcher's lock); the tick thread applies it at the next tick boundary.
"""

from __future__ import annotations

import os
import threading

from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter_service import ParameterService

#: The helper node's name: hidden (a leading underscore), one per process.
HELPER_NODE = "_quad_parameter_services_{pid}"


class _Host:
    """What ParameterService needs of a node: its name and create_service (on the helper node), and the
    parameter methods (of the graph node)."""

    def __init__(self, node, helper):
        self._node, self._helper = node, helper

    def get_name(self) -> str:
        return self._node.get_name()

    def create_service(self, *args, **kwargs):
        return self._helper.create_service(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._node, name)


class ParameterServer:
    """One helper node and thread per process, serving the parameter services of every node given to
    :meth:`serve`. :meth:`stop` ends the thread (before the nodes and the context go)."""

    def __init__(self, context=None):
        import rclpy

        # Without the process's arguments: its parameter file's ``/**: use_sim_time: true`` made the helper
        # subscribe to /clock, so this thread ran the executor once per tick in every process (5-6 % of a
        # core each, measured) and the plant published each /clock to one more reader per process.
        self._helper = rclpy.create_node(HELPER_NODE.format(pid=os.getpid()), context=context,
                                         start_parameter_services=False, enable_rosout=False,
                                         use_global_arguments=False)
        self._hosts: list[tuple[_Host, ParameterService]] = []
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self._helper)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="parameter-services", daemon=True)
        self._thread.start()

    def serve(self, node) -> None:
        host = _Host(node, self._helper)
        self._hosts.append((host, ParameterService(host)))  # ParameterService keeps only a weak reference
        self._executor.wake()

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:  # the context went down under us: nothing more to serve
                if self._stop.is_set():
                    return
                raise

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._executor.shutdown()
        self._helper.destroy_node()
