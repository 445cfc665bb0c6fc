"""The altitude controller node: ADIFTSMC (eqs 12-17) at the outer rate, publishing Vz."""

from __future__ import annotations

from quad_altitude_ctrl.params import ALTITUDE_SCHEMA, altitude_law_from_params
from quad_common import messages
from quad_common.node_support import OuterLoopNode, main_for
from quad_common.topics import ACCEL_Z


class AltitudeNode(OuterLoopNode):
    def __init__(self):
        super().__init__("altitude_controller", ALTITUDE_SCHEMA, ACCEL_Z)
        self.law = altitude_law_from_params(self.params)

    def compute(self, k, state, ref):
        vz = self.law.update(state.z, state.vz, ref.z, ref.z_dot, ref.z_ddot, self.outer_dt)
        return messages.accel_msg(self.timing.tick_time_ns(k), 0.0, 0.0, vz)


main = main_for(AltitudeNode)

if __name__ == "__main__":
    main()
