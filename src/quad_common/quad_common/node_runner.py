"""A node process: :func:`run_node` (init, spin, deliver, summary, shutdown), the exit codes a node ends
with, and :class:`StopSignals`, how every graph process (nodes, recorder, containers) reads its stop
signals."""

from __future__ import annotations

import signal
import sys
import time

import rclpy

from quad_common.params import ParameterError


def _skip_message_code_generator() -> None:
    """Keep rclpy's first type-support check from importing ROS's message code generator.

    That check imports rosidl_generator_py, whose ``__init__`` also imports its generator
    (``generate_py_impl``: rosidl_parser and the lark parser library) inside ``try/except ImportError``, for
    generating message code at build time, which no process of a run does: 60 ms of CPU in every node process
    (measured; a run starts nine, the fault suite hundreds). Marking the module absent makes that import fail
    the way the package allows for; the type support itself (``import_type_support``) loads as before. A
    process that has imported the generator already keeps it."""
    sys.modules.setdefault("rosidl_generator_py.generate_py_impl", None)


_skip_message_code_generator()

#: Stop signals this close together are one request: a process stopped (SIGSTOP) while quad run sent
#: SIGINT and then SIGCONT with SIGTERM gets both at once when it resumes, and "a second signal stops at
#: once" then raised KeyboardInterrupt wherever the tick was: once between a publish and its count, one
#: /clock in the bag more than the plant's summary said (stop_graph, measured); a resumed recorder
#: skipped its drain.
SIGNALS_TOGETHER_S = 0.5


class StopSignals:
    """The handler of SIGINT and SIGTERM in every graph process: it only counts stop requests (the spin
    loops poll ``count``). The first signal is a request to stop cleanly; a later one, unless it came with
    the first (within SIGNALS_TOGETHER_S), a request to stop at once. ``reason``: the first one's name."""

    def __init__(self, clock=time.monotonic):
        self.count = 0
        self.first: int | None = None
        self._first_at = 0.0
        self._clock = clock

    def __call__(self, signum, frame) -> None:
        now = self._clock()
        if self.first is None:
            self.first, self._first_at, self.count = signum, now, 1
        elif now - self._first_at >= SIGNALS_TOGETHER_S:
            self.count += 1

    @property
    def reason(self) -> str | None:
        return signal.Signals(self.first).name if self.first is not None else None


EXIT_OK = 0
EXIT_PARAMETERS = 2
EXIT_FAULT = 4


def run_node(node_class, argv=None) -> int:
    """Entry point body: init, spin with the EventsExecutor until the node finishes or is signalled,
    wait until what it published is delivered, write the exit summary, shut down. Returns the process
    exit code.

    SIGINT and SIGTERM end the spin without shutting the ROS context down first (rclpy's own handlers
    would), so a node stopped by Ctrl-C still hands its last messages to the recorder: nothing it
    counted as published is lost. The summary says which signal stopped it. A second signal stops at
    once, unless it came with the first (StopSignals). The parameter services run on a thread of their
    own (quad_common.param_services)."""

    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from quad_common.param_services import ParameterServer

    rclpy.init(args=argv if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    server = None
    code = EXIT_OK
    stop = StopSignals()

    def on_signal(signum, frame):
        stop(signum, frame)
        if stop.count > 1:
            raise KeyboardInterrupt
        if node is not None and not node.done.done():
            node.stop_by_signal(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            node = node_class()
        except ParameterError as err:
            print(f"{node_class.__name__}: parameter error: {err}", file=sys.stderr)
            return EXIT_PARAMETERS
        server = ParameterServer()
        server.serve(node)
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            # With no timeout, the EventsExecutor of rclpy 7.1 never returns and busy-waits even after
            # the future completes (measured); a bounded wait in a loop returns as soon as it does.
            while rclpy.ok() and not node.done.done() and not stop.count:
                executor.spin_until_future_complete(node.done, timeout_sec=0.5)
        except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
            pass
        code = node.exit_code
        if code != EXIT_OK:
            node.get_logger().error(f"{node.status}: {node.status_detail}")
        if rclpy.ok():
            try:
                if not node.wait_for_delivery():
                    node.get_logger().warning("exiting with published messages not acknowledged by all subscribers")
            except Exception as err:  # never fatal: the summary still gets written
                node.get_logger().warning(f"could not wait for delivery: {err}")
        node.write_summary()
    finally:
        if server is not None:
            server.stop()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def main_for(node_class):
    """A console-script ``main`` for a node class."""
    def main(argv=None):
        sys.exit(run_node(node_class, argv))
    return main
