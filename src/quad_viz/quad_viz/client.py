"""A small Foxglove WebSocket client (the ``websockets`` package, a development requirement): what the tests
and scripts/bench_graph.py connect to the live bridge with. It speaks the subset of the protocol a viewer
needs (ws-protocol spec v1): it reads ``serverInfo`` and ``advertise``, subscribes to topics by name, and
records every ``messageData`` (binary opcode 1: subscription id u32, log time u64, payload) with the wall
time it arrived, and every ``status``.

It offers ``foxglove.sdk.v1`` (the only subprotocol foxglove-sdk 0.30.3 accepts) and
``foxglove.websocket.v1`` (the original name), as the Foxglove app does.
"""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from dataclasses import dataclass, field

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA, TIME = 0x01, 0x02
_HEADER = struct.Struct("<BIQ")


@dataclass
class Received:
    topic: str
    log_time_ns: int
    wall_ns: int  # time.time_ns() at arrival
    data: bytes


@dataclass
class Session:
    """What a client saw."""

    subprotocol: str | None = None
    server_info: dict | None = None
    channels: dict[str, dict] = field(default_factory=dict)  # topic -> advertised channel
    messages: list[Received] = field(default_factory=list)
    statuses: list[dict] = field(default_factory=list)
    times: int = 0  # ``time`` messages (the server's clock)
    closed_by_server: bool = False  # the server went away (the run ended) before ``stop``
    error: str | None = None

    def of(self, topic: str) -> list[Received]:
        return [m for m in self.messages if m.topic == topic]


async def _connect(url: str, stop: threading.Event, connect_timeout_s: float):
    """A WebSocket connection to the server, retried every 0.1 s until ``connect_timeout_s`` (or ``stop``)."""
    import websockets

    deadline = time.monotonic() + connect_timeout_s
    while True:
        try:
            return await websockets.connect(url, subprotocols=list(SUBPROTOCOLS), max_size=None, open_timeout=5)
        except (TimeoutError, OSError, websockets.exceptions.InvalidHandshake):
            if time.monotonic() > deadline or stop.is_set():
                raise
            await asyncio.sleep(0.1)


def _on_text(message: dict, session: Session, topics, subscribed: dict[int, str]) -> list[dict]:
    """Record a JSON message of the server; the subscriptions to send for the wanted channels it advertises."""
    wanted = []
    if message.get("op") == "serverInfo":
        session.server_info = message
    elif message.get("op") == "status":
        session.statuses.append(message)
    elif message.get("op") == "advertise":
        for channel in message["channels"]:
            session.channels[channel["topic"]] = channel
            if channel["topic"] in topics and channel["topic"] not in subscribed.values():
                sub_id = len(subscribed) + 1
                subscribed[sub_id] = channel["topic"]
                wanted.append({"id": sub_id, "channelId": channel["id"]})
    return wanted


async def watch(url: str, topics, stop: threading.Event, session: Session, *, garbage: bool = False,
                connect_timeout_s: float = 30.0) -> Session:
    """Connect (retrying until ``connect_timeout_s``), subscribe to ``topics`` once advertised, record
    until ``stop`` is set. ``garbage``: first send what a broken client would (undecodable text and
    binary frames, a subscription to a channel that does not exist) to show it changes nothing."""
    import websockets

    ws = await _connect(url, stop, connect_timeout_s)
    session.subprotocol = ws.subprotocol
    subscribed: dict[int, str] = {}
    try:
        if garbage:
            await ws.send("{this is not json")
            await ws.send(b"\xfe\x00\x01garbage")
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 999, "channelId": 987654}]}))
            await ws.send(json.dumps({"op": "no_such_op"}))
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=0.1)
            except TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                session.closed_by_server = True
                break
            now = time.time_ns()
            if isinstance(frame, bytes):
                if frame[0] == MESSAGE_DATA:
                    _, sub_id, log_time = _HEADER.unpack_from(frame)
                    session.messages.append(Received(subscribed.get(sub_id, "?"), log_time, now,
                                                     bytes(frame[_HEADER.size:])))
                elif frame[0] == TIME:
                    session.times += 1
                continue
            wanted = _on_text(json.loads(frame), session, topics, subscribed)
            if wanted:
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
    finally:
        await ws.close()
    return session


class BackgroundClient:
    """:func:`watch` on a thread of its own: ``start()``, let the run go, ``stop()`` -> the Session."""

    def __init__(self, url: str, topics, *, garbage: bool = False):
        self.session = Session()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(url, tuple(topics), garbage), daemon=True)

    def _run(self, url, topics, garbage) -> None:
        try:
            asyncio.run(watch(url, topics, self._stop, self.session, garbage=garbage))
        except Exception as err:  # reported through the session: the caller asserts on it
            self.session.error = f"{type(err).__name__}: {err}"

    def start(self) -> BackgroundClient:
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 10.0) -> Session:
        self._stop.set()
        self._thread.join(timeout_s)
        return self.session
