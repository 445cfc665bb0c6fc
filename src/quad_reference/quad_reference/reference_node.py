"""The reference generator node: at each outer tick, the reference for every inner tick of the coming
outer period (one trajectory point per inner tick), so the inner loop can read psi_d at its own rate.
It is clocked by the plant's outer-tick state topic (it reads only the stamp)."""

from __future__ import annotations

from quad_common import messages
from quad_common.node_runner import main_for
from quad_common.node_support import QuadNode
from quad_common.topics import ODOM_OUTER, REFERENCE
from quad_reference.params import REFERENCE_SCHEMA, reference_from_params


class ReferenceNode(QuadNode):
    def __init__(self):
        super().__init__("reference", REFERENCE_SCHEMA)
        self.trajectory = reference_from_params(self.params)
        self.pub = self.publisher(REFERENCE)
        self._msg = None  # refilled every outer tick (quad_common.messages, ``out``)
        self.step_ns = self.timing.tick_time_ns(1)
        # It reads only the stamp, so a rejected (implausible) state still clocks its tick.
        self.subscribe(ODOM_OUTER, self.on_outer_tick, on_rejected=self.on_outer_tick)

    def on_outer_tick(self, msg) -> None:
        k = self.tick_of(msg)
        if k <= self.last_tick:
            return
        # Lockstep: outer ticks come in order (0, 5, 10, ...). A state stamped further ahead is a stray
        # message (the plant cannot be there yet): serving it would make the node skip the ticks between.
        if self.lockstep and k != (0 if self.last_tick < 0 else self.last_tick + self.timing.outer_every):
            return
        tick_time = self.timing.tick_time
        samples = [self.trajectory.evaluate(tick_time(k + j)) for j in range(self.timing.outer_every)]
        self._msg = messages.reference_msg(samples, self.timing.tick_time_ns(k), self.step_ns, out=self._msg)
        self.publish(self.pub, self._msg)
        self.progress(k)


main = main_for(ReferenceNode)

if __name__ == "__main__":
    main()
