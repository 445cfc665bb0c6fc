"""The horizontal position controller node: the active position law (RBFNNBC, eqs 26-34, by default) at
the outer rate, publishing Vx, Vy."""

from __future__ import annotations

from quad_common import messages
from quad_common.law_api import position_inputs
from quad_common.node_runner import main_for
from quad_common.node_support import OuterLoopNode
from quad_common.topics import ACCEL_XY
from quad_position_ctrl.params import POSITION_LAWS


class PositionNode(OuterLoopNode):
    safe_output = (0.0, 0.0)  # Vx = Vy = 0: level attitude
    def __init__(self):
        super().__init__("position_controller", POSITION_LAWS, ACCEL_XY)

    def law_inputs(self, state, ref):
        return position_inputs(state, ref)

    def unallocated(self, accel):
        return accel[0], accel[1]

    def output_msg(self, k, output):
        return messages.accel_msg(self.timing.tick_time_ns(k), output[0], output[1], 0.0)


main = main_for(PositionNode)

if __name__ == "__main__":
    main()
