"""The live bridge: the graph's topics served over the Foxglove WebSocket protocol, on foxglove-sdk.

    live_bridge --ros-args -p address:=127.0.0.1 -p port:=8765 -p rate_hz:=30.0 -p hold:=false

(or ``--params-file`` with quad_bringup's ``config/live_bridge.yaml``; ``quad run --live`` and
``quad replay --live`` start it themselves). What it does, and why:

* **Channels as foxglove_bridge advertises ROS 2 topics**: one per topic of quad_common.topics, schema name
  ``pkg/msg/Type``, schema encoding ``ros2msg`` with the text a bag stores for the type
  (quad_common.schemas.message_definition: the same bytes as the recorder's MCAP schema records), message
  encoding ``cdr``. Messages go out as the CDR bytes received, unchanged, with the message's header stamp
  (simulation time) as their log time, so a live plot and a plot of the bag agree. The server announces the
  ``time`` capability and broadcasts the stamps it forwards, as foxglove_bridge does with use_sim_time.
  It offers no client publishing, parameters or services: a client can watch, not command.
* **A topic is subscribed only while a client is subscribed to it**, raw (bytes, no decoding) and
  best-effort. A best-effort reader is never waited for: no reliable writer holds samples or blocks for it,
  and QuadNode.wait_for_delivery does not wait on it. A bridge that stops reading, dies, or loses its client
  therefore never stops or slows the run.
* **Periodic topics are polled, not called back**: a keep-last(1) reader on a node no executor spins, from
  which a wall-clock timer (twice ``rate_hz``) takes the newest sample. The bridge's Python then wakes a
  fixed number of times a second whatever the topic's rate: called back, each of the 500 Hz samples cost
  about 60 us of the bridge's CPU here (measured: 0.9 s of CPU over a 10 s flight for three 500 Hz
  topics), on the two cores the lockstep graph runs on. Event topics (/diagnostics) are called back, whole.
* **Not in the start-up handshake**: a publisher counts its matched subscribers (node_support), so a reader
  of the bridge matched early could stand in for a graph node not yet matched. With ``hold`` the bridge
  creates no subscription until released: ``SIGUSR1`` (the bring-up sends it once the plant has started) or,
  in the container, the plant's ``started`` flag. Clients may connect and subscribe before that; data
  flows from the release on.
* **At most ``rate_hz`` messages per topic and second of simulation time** (quad_viz.scene.SimRatePacer
  on the stamps of the polled samples); event topics (/diagnostics) are sent whole.
* **Bad input**: the server (foxglove-sdk) answers a client's malformed message or a subscription to an
  unknown channel with a status message and keeps the connection; a message on the bus whose stamp does
  not read (quad_common.cdr) is counted and not forwarded.

The log says ``live: listening on ws://HOST:PORT`` once the server is up (the bring-up waits for that line)
and ``live: summary {...}`` (JSON: clients, forwarded and undecodable messages per topic) at the end.
"""

from __future__ import annotations

import json
import signal
import threading
from collections import Counter, deque

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.type_support import check_for_type_support

from quad_common import cdr, schemas
from quad_common.message_types import message_class
from quad_common.node_params import declare_schema
from quad_common.node_runner import EXIT_OK, main_for
from quad_common.params import ParameterError
from quad_common.topics import ALL_TOPICS, Topic
from quad_viz.params import LIVE_SCHEMA
from quad_viz.scene import SimRatePacer

NODE_NAME = "live_bridge"
LISTENING = "live: listening on "
SUMMARY = "live: summary "
#: What the bridge asks of every topic: nothing a writer has to wait for. Periodic topics keep only their
#: newest sample (polled); event topics a few (called back).
POLLED_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_LAST, depth=1)
EVENT_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                       history=HistoryPolicy.KEEP_LAST, depth=10)


class _Listener:
    """foxglove-sdk's ServerListener: called on the server's threads, so it only queues the request; the
    node's timer acts on it (rclpy entities are created and destroyed on the executor's thread)."""

    def __init__(self, requests: deque):
        self.requests = requests

    def on_subscribe(self, client, channel) -> None:
        self.requests.append((channel.topic, client.id, True))

    def on_unsubscribe(self, client, channel) -> None:
        self.requests.append((channel.topic, client.id, False))


class LiveBridge(Node):
    """See the module doc. ``graph_started``: a callable that releases the hold once it returns True (the
    container's plant); a process is released by SIGUSR1 instead.

    It has what quad_common.node_runner.run_node asks of a node (``done``, ``exit_code``,
    ``stop_by_signal``, ``wait_for_delivery``, ``write_summary``), so its process runs like every node's."""

    def __init__(self, graph_started=None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        import foxglove
        from foxglove.websocket import Capability

        self.params = declare_schema(self, LIVE_SCHEMA)
        self.done = Future()
        self.status, self.status_detail, self.exit_code = None, "", EXIT_OK
        self.forwarded: Counter = Counter()
        self.undecodable: Counter = Counter()
        self.clients_seen: set[int] = set()
        self._graph_started = graph_started
        self._live_released = not self.params["hold"]
        self._release_requested = threading.Event()
        self._live_requests: deque = deque()
        self._live_clients: dict[str, set[int]] = {}
        self._live_subscriptions: dict[str, object] = {}  # topic -> event subscription, or (polled reader, sink)
        # The polled readers' node: in this context, in no executor, so no sample ever wakes a callback.
        self._readers = Node(f"{NODE_NAME}_readers", context=self.context, start_parameter_services=False)
        self._live_topics = {t.name: t for t in ALL_TOPICS}
        # Type support loads on a type's first subscription, 0.1 s each: do it now, not when the graph runs.
        for t in ALL_TOPICS:
            check_for_type_support(message_class(t.type_name))
        self._foxglove = foxglove.Context()  # not _context: rclpy.Node has one
        store = schemas.typestore()
        self._live_channels = {
            t.name: foxglove.Channel(
                t.name, message_encoding="cdr", context=self._foxglove,
                schema=foxglove.Schema(name=t.type_name, encoding="ros2msg",
                                       data=schemas.message_definition(t.type_name, store).encode()))
            for t in ALL_TOPICS}
        address, port = self.params["address"], self.params["port"]
        try:
            self.server = foxglove.start_server(
                name="quad", host=address, port=port, context=self._foxglove, capabilities=[Capability.Time],
                supported_encodings=["cdr"], server_listener=_Listener(self._live_requests))
        except RuntimeError as err:  # foxglove-sdk: "FoxgloveError: Failed to bind port: ..."
            raise ParameterError("port", f"cannot listen on {address}:{port}: {err}", node=NODE_NAME) from None
        self.url = f"ws://{address}:{self.server.port}"
        if self.params["hold"] and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGUSR1, lambda signum, frame: self._release_requested.set())
        self._time_pacer = SimRatePacer(self.params["rate_hz"])  # the server's clock, as often as the data
        period = min(0.05, 0.5 / self.params["rate_hz"])
        self._live_timer = self.create_timer(period, self._service, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(LISTENING + self.url + (" (holding subscriptions until the graph runs)"
                                                       if not self._live_released else ""))

    # Subscriptions follow the clients ------------------------------------------------------------------

    def release(self) -> None:
        """Allow DDS subscriptions from now on (thread- and signal-safe)."""
        self._release_requested.set()

    def _service(self) -> None:
        if not self._live_released and (self._release_requested.is_set()
                                   or (self._graph_started is not None and self._graph_started())):
            self._live_released = True
            self.get_logger().info("live: the graph runs: subscribing for the clients")
        while self._live_requests:
            topic, client, subscribed = self._live_requests.popleft()
            clients = self._live_clients.setdefault(topic, set())
            (clients.add if subscribed else clients.discard)(client)
            self.clients_seen.add(client)
        for name, clients in self._live_clients.items():
            wanted = bool(clients) and self._live_released
            if wanted and name not in self._live_subscriptions:
                self._live_subscriptions[name] = self._subscribe(self._live_topics[name])
            elif not wanted and name in self._live_subscriptions:
                entry = self._live_subscriptions.pop(name)
                if isinstance(entry, tuple):
                    self._readers.destroy_subscription(entry[0])
                else:
                    self.destroy_subscription(entry)
        for entry in self._live_subscriptions.values():
            if isinstance(entry, tuple):
                reader, sink = entry
                taken = reader.handle.take_message(reader.msg_type, True)  # as rclpy.wait_for_message takes
                if taken is not None:
                    sink(taken[0])

    def _subscribe(self, topic: Topic):
        sink = self._forwarder(topic)
        if topic.rate == "event":
            return self.create_subscription(message_class(topic.type_name), topic.name, sink, EVENT_QOS, raw=True)
        reader = self._readers.create_subscription(message_class(topic.type_name), topic.name, lambda _: None,
                                                   POLLED_QOS, raw=True)
        return reader, sink

    def _forwarder(self, topic: Topic):
        """The sink of a topic's samples: read the stamp, pace (periodic topics), send."""
        channel = self._live_channels[topic.name]
        pacer = None if topic.rate == "event" else SimRatePacer(self.params["rate_hz"])
        forwarded, server, time_pacer = self.forwarded, self.server, self._time_pacer

        def forward(data: bytes) -> None:
            try:
                stamp = cdr.stamp_ns(data, topic.type_name)
            except cdr.CdrError:
                self.undecodable[topic.name] += 1
                return
            if pacer is not None and not pacer.due(stamp):
                return
            channel.log(data, log_time=stamp)
            forwarded[topic.name] += 1
            if pacer is not None and time_pacer.due(stamp):
                server.broadcast_time(stamp)

        return forward

    # What run_node asks of a node ------------------------------------------------------------------------

    def stop_by_signal(self, signum: int) -> None:
        """SIGINT or SIGTERM (from a signal handler): end the spin; the summary is written after it."""
        if self.status is None:
            self.status = "stopped"
            self.status_detail = f"{signal.Signals(signum).name} received"
        if not self.done.done():
            self.done.set_result("stopped")

    def wait_for_delivery(self, timeout_s: float = 0.0) -> bool:
        return True  # it publishes nothing over DDS

    def summary(self) -> dict:
        return {"url": self.url, "clients": len(self.clients_seen), "forwarded": dict(self.forwarded),
                "undecodable": dict(self.undecodable)}

    def write_summary(self) -> None:
        """Stop serving and log the summary line."""
        self.server.stop()
        self.get_logger().info(SUMMARY + json.dumps(self.summary(), sort_keys=True))

    def destroy_node(self) -> None:
        self._readers.destroy_node()
        super().destroy_node()


main = main_for(LiveBridge)

if __name__ == "__main__":
    main()
