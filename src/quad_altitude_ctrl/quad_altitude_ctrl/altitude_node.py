"""The altitude controller node: the active altitude law (ADIFTSMC, eqs 12-17, by default) at the outer
rate, publishing Vz."""

from __future__ import annotations

from quad_altitude_ctrl.params import ALTITUDE_LAWS
from quad_common import messages
from quad_common.law_api import altitude_inputs
from quad_common.node_runner import main_for
from quad_common.node_support import OuterLoopNode
from quad_common.topics import ACCEL_Z


class AltitudeNode(OuterLoopNode):
    safe_output = 0.0  # Vz = 0: the attitude node's eq (9) then asks for hover thrust
    def __init__(self):
        super().__init__("altitude_controller", ALTITUDE_LAWS, ACCEL_Z)

    def law_inputs(self, state, ref):
        return altitude_inputs(state, ref)

    def unallocated(self, accel):
        return accel[2]

    def output_msg(self, k, vz):
        return messages.accel_msg(self.timing.tick_time_ns(k), 0.0, 0.0, vz)


main = main_for(AltitudeNode)

if __name__ == "__main__":
    main()
