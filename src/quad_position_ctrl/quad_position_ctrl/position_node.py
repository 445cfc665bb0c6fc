"""The horizontal position controller node: RBFNNBC (eqs 26-34) at the outer rate, publishing Vx, Vy."""

from __future__ import annotations

from quad_common import messages
from quad_common.node_support import OuterLoopNode, main_for
from quad_common.topics import ACCEL_XY
from quad_position_ctrl.params import POSITION_SCHEMA, position_law_from_params


class PositionNode(OuterLoopNode):
    def __init__(self):
        super().__init__("position_controller", POSITION_SCHEMA, ACCEL_XY)
        self.law = position_law_from_params(self.params)

    def compute(self, k, state, ref):
        vx, vy = self.law.update(state.x, state.vx, state.y, state.vy, ref.x, ref.x_dot, ref.x_ddot,
                                 ref.y, ref.y_dot, ref.y_ddot, self.outer_dt)
        return messages.accel_msg(self.timing.tick_time_ns(k), vx, vy, 0.0)


main = main_for(PositionNode)

if __name__ == "__main__":
    main()
