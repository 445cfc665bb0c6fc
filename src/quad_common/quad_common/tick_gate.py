"""The lockstep tick gate (:class:`TickGate`): a tick's inputs collected, a tick fired once they are all
present, bounded to a horizon, with stand-ins for rejected messages (``UNAVAILABLE`` before any good
one). Pure: no rclpy."""

from __future__ import annotations

import time


class _Unavailable:
    """Stands in a tick's inputs for an input whose message was rejected before any good one came."""

    def __repr__(self) -> str:
        return "UNAVAILABLE"


UNAVAILABLE = _Unavailable()



class TickGate:
    """Collects the inputs of each tick and fires once a tick's required inputs are all present.

    ``required(tick)`` names the inputs a tick needs; callers ``put(name, tick, msg)`` with the tick a
    message *serves* (the observer files the wrench stamped k-1 under tick k). Ticks fire in increasing
    order, each ``step`` ticks after the previous one (the outer loops' gates step by the outer period).
    In real-time mode nothing waits: ``put`` of the ``trigger`` input fires at once with the
    latest message of every other input.

    Bounded: a message stamped more than ``horizon`` ticks past the next tick is dropped and counted
    (``on_dropped(name, tick)``), so a flood of future-stamped messages can neither grow the queue nor
    slow each insert down (lockstep messages are never more than about one outer period ahead).

    ``substitute`` stands in for a rejected message. In lockstep it does not fire the tick at once: the
    stand-in waits until :meth:`apply_stand_ins` (the node's watchdog, ``STAND_IN_WAIT_S`` later), and a
    plausible message of the same tick that arrives meanwhile, before or after the rejected one, wins.

    Lost inputs (``on_lost(name, reason)``, once until the input recovers): ``streak_limit`` ticks in a
    row served by a stand-in (lockstep) or rejected messages in a row (real time); and in real time an
    input whose latest message is more than ``stale_after`` ticks older than the trigger's."""

    def __init__(self, required, on_complete, realtime: bool = False, trigger: str | None = None, step: int = 1,
                 horizon: int | None = None, streak_limit: int | None = None, stale_after: int | None = None,
                 on_dropped=None, on_lost=None):
        self.required = required
        self.on_complete = on_complete
        self.realtime = realtime
        self.trigger = trigger
        self.step = step
        self.horizon = horizon
        self.streak_limit = streak_limit
        self.stale_after = stale_after
        self.on_dropped = on_dropped or (lambda name, tick: None)
        self.on_lost = on_lost or (lambda name, reason: None)
        self.inputs: set[str] = set()  # every input fed to the gate (gate_input adds them)
        self.pending: dict[int, dict[str, object]] = {}
        self._substituted: set[tuple[int, str]] = set()  # (tick, name) filled by a stand-in
        self._stand_ins: dict[tuple[int, str], tuple[object, int]] = {}  # waiting: (msg, arrival ns)
        self.streaks: dict[str, int] = {}
        self.lost: set[str] = set()
        self.latest: dict[str, object] = {}
        self.latest_tick: dict[str, int] = {}
        self._first_trigger: int | None = None
        self.fired = -step  # the first tick is 0
        self._next_since_ns = time.monotonic_ns()  # when the next tick became the next one

    def _beyond_horizon(self, name: str, tick: int) -> bool:
        if self.horizon is not None and tick > self.fired + self.step + self.horizon:
            self.on_dropped(name, tick)
            return True
        return False

    def _count(self, name: str, rejected: bool) -> None:
        if not rejected:
            self.streaks[name] = 0
            self.lost.discard(name)
            return
        self.streaks[name] = n = self.streaks.get(name, 0) + 1
        if self.streak_limit is not None and n >= self.streak_limit and name not in self.lost:
            self.lost.add(name)
            self.on_lost(name, f"{n} {'messages' if self.realtime else 'ticks'} in a row rejected")

    def put(self, name: str, tick: int, msg) -> None:
        if self.realtime:
            self.latest[name] = msg
            self.latest_tick[name] = tick
            self._count(name, rejected=False)
            if name == self.trigger:
                self._check_stale(tick)
                self.on_complete(tick, dict(self.latest))
            return
        if tick <= self.fired or self._beyond_horizon(name, tick):
            return  # a late duplicate for a tick already served, or a stray far ahead
        inputs = self.pending.setdefault(tick, {})
        if name in inputs and (tick, name) not in self._substituted:
            return  # a duplicate: the first plausible message of a tick is the one used
        self._substituted.discard((tick, name))
        self._stand_ins.pop((tick, name), None)
        inputs[name] = msg
        self._fire_ready()

    def substitute(self, name: str, tick: int, msg) -> None:
        if self.realtime:
            self._count(name, rejected=True)
            if name == self.trigger:
                self.on_complete(tick, {**self.latest, name: self.latest.get(name, msg)})
            return
        if tick <= self.fired or self._beyond_horizon(name, tick) or name in self.pending.get(tick, {}):
            return
        self._stand_ins.setdefault((tick, name), (msg, time.monotonic_ns()))

    def apply_stand_ins(self, waited_since_ns: int | None = None) -> None:
        """Fill the next tick's inputs that are still missing with their stand-ins, if each has waited
        since before ``waited_since_ns`` (None: at once) both as a stand-in and as the next tick's gap,
        and fire what is complete. Only the next tick: a stand-in for a tick further ahead must not be
        in place when that tick's plausible message is merely not there yet."""
        if not self._stand_ins:
            return
        tick = self.fired + self.step
        for (stand_tick, name), (msg, arrival) in list(self._stand_ins.items()):
            if stand_tick != tick:
                continue
            if waited_since_ns is not None and max(arrival, self._next_since_ns) >= waited_since_ns:
                continue
            del self._stand_ins[(stand_tick, name)]
            inputs = self.pending.setdefault(tick, {})
            if name not in inputs:
                inputs[name] = msg
                self._substituted.add((tick, name))
        self._fire_ready()

    def _check_stale(self, tick: int) -> None:
        if self._first_trigger is None:
            self._first_trigger = tick
        if self.stale_after is None:
            return
        for name in self.inputs - {self.trigger}:
            age = tick - self.latest_tick.get(name, self._first_trigger)
            if age > self.stale_after and name not in self.lost:
                self.lost.add(name)
                self.on_lost(name, f"no new message for {age} ticks")

    def _fire_ready(self) -> None:
        while self.pending:
            tick = min(self.pending)
            inputs = self.pending[tick]
            # Only the next tick in sequence fires: a message stamped ahead (a stray or injected one) waits
            # for its turn instead of making the gate skip the ticks in between.
            if tick != self.fired + self.step or any(n not in inputs for n in self.required(tick)):
                return
            del self.pending[tick]
            self.fired = tick
            self._next_since_ns = time.monotonic_ns()
            for name in inputs:
                self._count(name, rejected=(tick, name) in self._substituted)
            if self._substituted:
                self._substituted = {entry for entry in self._substituted if entry[0] > tick}
            if self._stand_ins:
                self._stand_ins = {key: v for key, v in self._stand_ins.items() if key[0] > tick}
            self.on_complete(tick, inputs)

    def missing(self) -> list[str]:
        """Inputs the oldest pending tick still lacks (or the next tick's, if nothing is pending)."""
        tick = self.fired + self.step
        have = self.pending.get(tick, {})
        return [n for n in self.required(tick) if n not in have]


def any_unavailable(inputs: dict) -> bool:
    """Whether a tick's inputs hold an UNAVAILABLE stand-in (a rejected first message)."""
    return any(v is UNAVAILABLE for v in inputs.values())
